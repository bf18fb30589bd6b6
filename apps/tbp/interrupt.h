// SIGINT and SIGTERM for the batch commands. The first signal asks the run to stop: the source
// emits nothing more, the samples in flight finish, and the command writes its manifest and
// exits 128 + the signal (130, 143). A second signal ends the process at once, as the default
// action would, unless it comes within 2 s of the first: that is the same Ctrl-C arriving
// twice (from the terminal and forwarded by torchrun), and it is ignored.
#pragma once

namespace tbp {

// Installs the handlers (idempotent).
void InstallInterruptHandlers();

// 0 until a signal arrived; then SIGINT or SIGTERM.
int InterruptSignal();

// "SIGINT" or "SIGTERM".
const char* InterruptSignalName();
// The same name for a signal another rank reported: "SIGTERM" for SIGTERM, else "SIGINT".
const char* SignalName(int signal);

}  // namespace tbp
