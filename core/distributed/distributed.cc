#include "core/distributed/distributed.h"

// c10d's Gloo process group is compiled in only with this defined (Debian's libtorch ships
// it; the Gloo headers come from libgloo-dev).
#ifndef USE_C10D_GLOO
#define USE_C10D_GLOO
#endif
#include <ATen/ATen.h>
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <sstream>
#include <thread>

#include <cmath>

#include "core/distributed/nccl_group.h"

namespace tbp::dist {
namespace {

using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

constexpr milliseconds kHeartbeatPeriod{500};
// A rank whose counter did not move over this long (five periods) is gone.
constexpr milliseconds kLostAfter{2500};
constexpr milliseconds kPollPeriod{100};

milliseconds ToMilliseconds(double seconds) { return milliseconds(static_cast<int64_t>(seconds * 1000.0)); }

bool IsLoopback(const std::string& addr) { return addr == "localhost" || addr.rfind("127.", 0) == 0 || addr == "::1"; }

std::vector<uint8_t> Bytes(const std::string& s) { return {s.begin(), s.end()}; }
std::string String(const std::vector<uint8_t>& b) { return {b.begin(), b.end()}; }

// The store at the launcher's address: ours (rank 0 hosts it) or torchrun's agent's.
c10::intrusive_ptr<c10d::Store> OpenStore(const LaunchEnvironment& env, bool host, milliseconds timeout) {
  c10d::TCPStoreOptions options;
  options.port = static_cast<uint16_t>(env.master_port);
  options.isServer = host;
  options.waitWorkers = false;  // the process group's own connect waits for every rank
  options.timeout = timeout;
  c10::intrusive_ptr<c10d::Store> store = c10::make_intrusive<c10d::TCPStore>(env.master_addr, options);
  if (env.agent_hosts_store) {
    store = c10::make_intrusive<c10d::PrefixStore>("/worker/attempt_" + std::to_string(env.restart_count), store);
  }
  return store;
}

std::string HeartbeatKey(int rank) { return "tbp/heartbeat/" + std::to_string(rank); }
std::string AbortKey(int rank) { return "tbp/abort/" + std::to_string(rank); }
std::string StopKey(int rank) { return "tbp/stop/" + std::to_string(rank); }

// "rank 1, rank 3 stopped responding (no heartbeat for 2.5 s)"
std::string StoppedResponding(const std::vector<int>& ranks) {
  std::ostringstream m;
  for (size_t i = 0; i < ranks.size(); ++i) m << (i ? ", " : "") << "rank " << ranks[i];
  m << " stopped responding (no heartbeat for " << std::chrono::duration<double>(kLostAfter).count() << " s)";
  return m.str();
}

std::string FirstLine(std::string message) {
  if (const size_t newline = message.find('\n'); newline != std::string::npos) message.resize(newline);
  return message.empty() ? "unknown error" : message;
}

}  // namespace

struct Distributed::Connection {
  c10::intrusive_ptr<c10d::Store> store;  // the collectives' thread
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;
  std::unique_ptr<DeviceCollectives> device_group;  // NCCL's, once BindDevice gave a GPU
  c10::intrusive_ptr<c10d::Store> heartbeat_store;  // the heartbeat thread's own connection
  std::mutex heartbeat_mutex;                       // guards heartbeat_store
  std::thread heartbeat;
  std::mutex stop_mutex;
  std::condition_variable stop_cv;
  bool stop = false;
  std::atomic<bool> store_lost{false};
  milliseconds timeout{0};
  // PeerStop's last read of the store, and when it was made.
  std::mutex peer_stop_mutex;
  std::optional<StopRequest> peer_stop;
  Clock::time_point peer_stop_read_at{};

  void Beat(int rank) {
    std::unique_lock<std::mutex> lock(stop_mutex);
    while (!stop) {
      try {
        std::lock_guard<std::mutex> guard(heartbeat_mutex);
        heartbeat_store->add(HeartbeatKey(rank), 1);
        store_lost = false;
      } catch (const std::exception&) {
        store_lost = true;
      }
      stop_cv.wait_for(lock, kHeartbeatPeriod, [&] { return stop; });
    }
  }

  ~Connection() {
    {
      std::lock_guard<std::mutex> lock(stop_mutex);
      stop = true;
    }
    stop_cv.notify_all();
    if (heartbeat.joinable()) heartbeat.join();
  }
};

Distributed::Distributed(LaunchEnvironment env) : env_(std::move(env)) {}
Distributed::~Distributed() = default;

std::shared_ptr<Distributed> Distributed::Single() {
  return std::shared_ptr<Distributed>(new Distributed(LaunchEnvironment{}));
}

StatusOr<std::shared_ptr<Distributed>> Distributed::FromProcessEnvironment() {
  TBP_ASSIGN_OR_RETURN(LaunchEnvironment env, ReadLaunchEnvironment(ProcessEnvironment()));
  return Connect(env);
}

StatusOr<std::shared_ptr<Distributed>> Distributed::Connect(const LaunchEnvironment& env) {
  if (!env.distributed()) {
    std::shared_ptr<Distributed> single(new Distributed(env));
    return single;
  }
  std::shared_ptr<Distributed> d(new Distributed(env));
  auto c = std::make_unique<Connection>();
  c->timeout = ToMilliseconds(env.timeout_seconds);
  const std::string where = env.master_addr + ":" + std::to_string(env.master_port);
  try {
    const bool host = !env.agent_hosts_store && env.rank == 0;
    c->store = OpenStore(env, host, c->timeout);
    c->heartbeat_store = OpenStore(env, /*host=*/false, std::min(c->timeout, milliseconds(10000)));
  } catch (const std::exception& e) {
    return FailedPreconditionError(StrCat()
                                   << env.Describe() << ": cannot reach the store at " << where << ": " << e.what());
  }
  try {
    auto options = c10d::ProcessGroupGloo::Options::create(c->timeout);
    // A Gloo device binds this rank's own address: the named interface, loopback for a
    // one-machine job, else the address this host name resolves to.
    if (const char* ifname = std::getenv("GLOO_SOCKET_IFNAME"); ifname && *ifname) {
      options->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
    } else if (IsLoopback(env.master_addr)) {
      options->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    } else {
      options->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    }
    options->threads = 2;
    auto group_store = c10::make_intrusive<c10d::PrefixStore>("tbp/gloo", c->store);
    c->group = c10::make_intrusive<c10d::ProcessGroupGloo>(group_store, env.rank, env.world_size, options);
  } catch (const std::exception& e) {
    return InternalError(StrCat() << env.Describe() << ": the process group did not form within " << env.timeout_seconds
                                  << " s (store " << where << "): " << e.what());
  }
  Connection* raw = c.get();
  const int rank = env.rank;
  c->heartbeat = std::thread([raw, rank] { raw->Beat(rank); });
  d->connection_ = std::move(c);
  return d;
}

std::vector<int> Distributed::SilentRanks(const std::vector<int>& candidates) {
  Connection& c = *connection_;
  auto read = [&](int r) {
    std::lock_guard<std::mutex> guard(c.heartbeat_mutex);  // per read: our own heartbeat keeps going
    return c.heartbeat_store->add(HeartbeatKey(r), 0);
  };
  std::vector<int64_t> before;
  for (int r : candidates) before.push_back(read(r));
  std::this_thread::sleep_for(kLostAfter);
  std::vector<int> silent;
  for (size_t i = 0; i < candidates.size(); ++i) {
    if (read(candidates[i]) == before[i]) silent.push_back(candidates[i]);
  }
  return silent;
}

std::string Distributed::AbortMessages() {
  std::ostringstream m;
  try {
    std::lock_guard<std::mutex> guard(connection_->heartbeat_mutex);
    for (int r = 0; r < env_.world_size; ++r) {
      if (r == env_.rank || !connection_->heartbeat_store->check({AbortKey(r)})) continue;
      m << (m.tellp() > 0 ? "; " : "") << "rank " << r
        << " failed: " << String(connection_->heartbeat_store->get(AbortKey(r)));
    }
  } catch (const std::exception&) {
  }
  return m.str();
}

Status Distributed::Failure(const std::string& what, const std::string& error) {
  std::ostringstream m;
  m << what << " failed on rank " << env_.rank << " of " << env_.world_size << ": ";
  // A rank that failed by itself says why before it leaves (Abort); that is the cause.
  if (const std::string aborted = AbortMessages(); !aborted.empty()) {
    m << aborted << "; c10d: " << error;
    return InternalError(m.str());
  }
  std::vector<int> others, lost;
  for (int r = 0; r < env_.world_size; ++r) {
    if (r != env_.rank) others.push_back(r);
  }
  bool store_reachable = !connection_->store_lost;
  if (store_reachable) {
    try {
      lost = SilentRanks(others);
    } catch (const std::exception&) {
      store_reachable = false;
    }
  }
  if (!store_reachable) {
    m << "the store at " << env_.master_addr << ":" << env_.master_port << " is gone ("
      << (env_.agent_hosts_store ? "the torchrun agent hosts it" : "rank 0 hosts it: rank 0 stopped responding") << ")";
  } else if (!lost.empty()) {
    m << StoppedResponding(lost);
  } else {
    m << "every rank is still alive";
  }
  m << "; c10d: " << error;
  return InternalError(m.str());
}

void Distributed::Abort(const std::string& message) {
  if (!distributed()) return;
  try {
    std::lock_guard<std::mutex> guard(connection_->heartbeat_mutex);
    connection_->heartbeat_store->set(AbortKey(env_.rank), Bytes(message));
  } catch (const std::exception&) {
    return;  // the store is gone: nobody is left to tell
  }
  // Closing the process groups ends the peers' pending collectives now rather than at their
  // timeout; rank 0 keeps the store up a moment longer so that they can read why.
  if (connection_->device_group) connection_->device_group->Abort();
  connection_->group.reset();
  if (!env_.agent_hosts_store && env_.rank == 0) std::this_thread::sleep_for(kLostAfter + kLostAfter);
}

void Distributed::RequestStop(int signal) {
  if (!distributed()) return;
  try {
    std::lock_guard<std::mutex> guard(connection_->heartbeat_mutex);
    connection_->heartbeat_store->set(StopKey(env_.rank), Bytes(std::to_string(signal)));
  } catch (const std::exception&) {
    // The store is gone: the others learn it from their own collectives.
  }
}

std::optional<Distributed::StopRequest> Distributed::PeerStop(bool fresh) {
  if (!distributed()) return std::nullopt;
  Connection& c = *connection_;
  std::lock_guard<std::mutex> peer_guard(c.peer_stop_mutex);
  if (c.peer_stop || (!fresh && Clock::now() - c.peer_stop_read_at < kPollPeriod)) return c.peer_stop;
  c.peer_stop_read_at = Clock::now();
  try {
    std::lock_guard<std::mutex> guard(c.heartbeat_mutex);
    for (int r = 0; r < env_.world_size; ++r) {
      if (r == env_.rank || !c.heartbeat_store->check({StopKey(r)})) continue;
      c.peer_stop = StopRequest{r, std::atoi(String(c.heartbeat_store->get(StopKey(r))).c_str())};
      break;
    }
  } catch (const std::exception&) {
    // Unreachable store: no stop known; the run's own collectives report the loss.
  }
  return c.peer_stop;
}

Status Distributed::WaitForEveryRank(const std::string& what) {
  if (!distributed()) return OkStatus();
  const std::string tag = "tbp/wait/" + std::to_string(waits_++) + "/";
  auto key = [&](const std::string& phase, int rank) { return tag + phase + std::to_string(rank); };
  // Sets this rank's key of `phase`, then waits until every rank's is set. Only silence (a
  // rank whose key is missing and whose heartbeat stopped) or an abort ends it early.
  auto mark_and_wait = [&](const std::string& phase) -> Status {
    std::vector<int64_t> last(env_.world_size, -1);
    std::vector<Clock::time_point> moved(env_.world_size, Clock::now());
    try {
      connection_->store->set(key(phase, env_.rank), Bytes("1"));
    } catch (const std::exception& e) {
      return Failure(what, FirstLine(e.what()));
    }
    while (true) {
      std::vector<int> missing;
      try {
        for (int r = 0; r < env_.world_size; ++r) {
          if (!connection_->store->check({key(phase, r)})) missing.push_back(r);
        }
        if (missing.empty()) return OkStatus();
        for (int r : missing) {
          const int64_t beat = connection_->store->add(HeartbeatKey(r), 0);
          if (beat != last[r]) last[r] = beat, moved[r] = Clock::now();
        }
      } catch (const std::exception& e) {
        return Failure(what, FirstLine(e.what()));
      }
      if (const std::string aborted = AbortMessages(); !aborted.empty()) {
        return InternalError(StrCat() << what << " failed on rank " << env_.rank << " of " << env_.world_size << ": "
                                      << aborted);
      }
      std::vector<int> lost;
      for (int r : missing) {
        if (Clock::now() - moved[r] > kLostAfter) lost.push_back(r);
      }
      if (!lost.empty()) {
        return InternalError(StrCat() << what << " failed on rank " << env_.rank << " of " << env_.world_size << ": "
                                      << StoppedResponding(lost) << " before it got here");
      }
      std::this_thread::sleep_for(kPollPeriod);
    }
  };
  TBP_RETURN_IF_ERROR(mark_and_wait("arrived"));
  // Rank 0 hosts the store, so it leaves last: the others mark that they saw every arrival
  // and go; rank 0 waits for those marks (a rank that has marked may exit, its heartbeat
  // no longer matters).
  if (env_.rank != 0) {
    try {
      connection_->store->set(key("left", env_.rank), Bytes("1"));
    } catch (const std::exception& e) {
      return Failure(what, FirstLine(e.what()));
    }
    return OkStatus();
  }
  return mark_and_wait("left");
}

namespace {

// Waits for `work` and turns its failure into the message the caller names.
std::string WaitFor(const c10::intrusive_ptr<c10d::Work>& work, milliseconds timeout) {
  try {
    // Gloo throws when the time is up; a backend may instead say that the work is not done.
    if (!work->wait(timeout)) {
      return StrCat() << "not done within " << std::chrono::duration<double>(timeout).count() << " s";
    }
    return {};
  } catch (const std::exception& e) {
    return FirstLine(e.what());
  }
}

}  // namespace

Status Distributed::BindDevice(c10::Device device) {
  TBP_RET_CHECK(!device_bound_ || device == device_,
                env_.Describe() << ": this rank computes on " << device_ << " already, not on " << device);
  device_ = device;
  device_bound_ = true;
  if (!distributed() || !device.is_cuda() || connection_->device_group) return OkStatus();
  // NCCL's set-up has no deadline of its own: every rank is known to be there first.
  TBP_RETURN_IF_ERROR(Barrier("the barrier before NCCL's set-up"));
  c10::intrusive_ptr<c10d::Store> store;
  try {
    store = OpenStore(env_, /*host=*/false, connection_->timeout);
  } catch (const std::exception& e) {
    return FailedPreconditionError(StrCat() << env_.Describe()
                                            << ": cannot reach the store for NCCL's group: " << FirstLine(e.what()));
  }
  TBP_ASSIGN_OR_RETURN(connection_->device_group, ConnectNccl(store, env_, device, connection_->timeout));
  return OkStatus();
}

Status Distributed::CheckCollectiveTensor(const at::Tensor& t, const std::string& what, const char* op) const {
  if (!connection_->device_group) {
    TBP_RET_CHECK(t.defined() && t.device().is_cpu() && t.is_contiguous(),
                  what << ": " << op << " needs contiguous CPU tensors");
    return OkStatus();
  }
  TBP_RET_CHECK(t.defined() && (t.device().is_cpu() || t.device() == device_) && t.is_contiguous(),
                what << ": " << op << " needs contiguous tensors on the CPU or on this rank's " << device_ << ", got "
                     << (t.defined() ? t.device().str() : std::string("an undefined tensor")));
  return OkStatus();
}

Status Distributed::EachTensor(std::vector<at::Tensor>& tensors, const std::string& what, const char* op,
                               const StartCollective& start) {
  if (!distributed() || tensors.empty()) return OkStatus();
  for (const at::Tensor& t : tensors) TBP_RETURN_IF_ERROR(CheckCollectiveTensor(t, what, op));
  TBP_RET_CHECK(connection_->group, what << ": this rank aborted; its process group is closed");
  for (at::Tensor& t : tensors) {
    std::vector<at::Tensor> one{t};
    std::string error;
    try {
      error = WaitFor(start(one, !t.device().is_cpu()), connection_->timeout);
    } catch (const std::exception& e) {
      error = FirstLine(e.what());
    }
    if (!error.empty()) return Failure(what, error);
  }
  return OkStatus();
}

Status Distributed::AllReduceSum(std::vector<at::Tensor>& tensors, const std::string& what) {
  return EachTensor(tensors, what, "all-reduce", [&](std::vector<at::Tensor>& one, bool on_device) {
    return on_device ? connection_->device_group->AllReduceSum(one) : connection_->group->allreduce(one);
  });
}

Status Distributed::AllReduceSum(at::Tensor& tensor, const std::string& what) {
  std::vector<at::Tensor> one{tensor};
  return AllReduceSum(one, what);
}

Status Distributed::Broadcast(std::vector<at::Tensor>& tensors, int root, const std::string& what) {
  c10d::BroadcastOptions options;
  options.rootRank = root;
  return EachTensor(tensors, what, "broadcast", [&](std::vector<at::Tensor>& one, bool on_device) {
    return on_device ? connection_->device_group->Broadcast(one, root) : connection_->group->broadcast(one, options);
  });
}

Status Distributed::BroadcastBytes(std::string* bytes, int root, const std::string& what) {
  if (!distributed()) return OkStatus();
  at::Tensor size = at::full({1}, rank() == root ? static_cast<int64_t>(bytes->size()) : 0, at::kLong);
  std::vector<at::Tensor> sizes{size};
  TBP_RETURN_IF_ERROR(Broadcast(sizes, root, what));
  const int64_t n = size.item<int64_t>();
  at::Tensor data = at::empty({std::max<int64_t>(1, n)}, at::kByte);
  if (rank() == root && n > 0) std::memcpy(data.data_ptr(), bytes->data(), n);
  std::vector<at::Tensor> payload{data};
  TBP_RETURN_IF_ERROR(Broadcast(payload, root, what));
  if (rank() != root) bytes->assign(static_cast<const char*>(data.data_ptr()), n);
  return OkStatus();
}

Status Distributed::Barrier(const std::string& what) {
  if (!distributed()) return OkStatus();
  // A one-element all-reduce rather than Gloo's barrier: it reports a lost peer the same way.
  at::Tensor token = at::ones({1}, at::kLong);
  return AllReduceSum(token, what);
}

StatusOr<std::vector<std::string>> Distributed::AllGather(const std::string& key, const std::string& value) {
  if (!distributed()) return std::vector<std::string>{value};
  return GatherUnder("tbp/gather/" + std::to_string(gathers_++) + "/" + key + "/", key, value);
}

StatusOr<std::vector<std::string>> Distributed::AllGatherNamed(const std::string& key, const std::string& value) {
  if (!distributed()) return std::vector<std::string>{value};
  return GatherUnder("tbp/gather/named/" + key + "/", key, value);
}

StatusOr<std::vector<std::string>> Distributed::GatherUnder(const std::string& base, const std::string& key,
                                                            const std::string& value) {
  std::vector<std::string> values(world_size());
  try {
    connection_->store->set(base + std::to_string(rank()), Bytes(value));
    for (int r = 0; r < world_size(); ++r) {
      const std::string k = base + std::to_string(r);
      connection_->store->wait({k}, connection_->timeout);
      values[r] = String(connection_->store->get(k));
    }
  } catch (const std::exception& e) {
    return Failure("exchanging '" + key + "' through the store", FirstLine(e.what()));
  }
  return values;
}

void ThrowIfError(const Status& status) {
  if (!status.ok()) throw std::runtime_error(status.message());
}

}  // namespace tbp::dist
