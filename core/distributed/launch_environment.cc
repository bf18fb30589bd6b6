#include "core/distributed/launch_environment.h"

#include <cerrno>
#include <cstdlib>
#include <sstream>

namespace tbp::dist {
namespace {

StatusOr<long> ParseInteger(const std::string& name, const std::string& value, long min, long max) {
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(value.c_str(), &end, 10);
  TBP_RET_CHECK(!value.empty() && end && *end == '\0' && errno == 0, name << "='" << value << "' is not an integer");
  TBP_RET_CHECK(v >= min && v <= max, name << "=" << v << " is outside [" << min << ", " << max << "]");
  return v;
}

}  // namespace

std::string LaunchEnvironment::Describe() const {
  std::ostringstream s;
  s << "rank " << rank << " of " << world_size << " (local " << local_rank << " of " << local_world_size << ")";
  if (distributed())
    s << ", store " << master_addr << ":" << master_port << (agent_hosts_store ? " (torchrun agent)" : "");
  return s.str();
}

EnvLookup ProcessEnvironment() {
  return [](const std::string& name) -> std::optional<std::string> {
    const char* v = std::getenv(name.c_str());
    if (v == nullptr) return std::nullopt;
    return std::string(v);
  };
}

StatusOr<LaunchEnvironment> ReadLaunchEnvironment(const EnvLookup& env) {
  LaunchEnvironment e;
  if (auto t = env("TBP_DIST_TIMEOUT_S")) {
    char* end = nullptr;
    e.timeout_seconds = std::strtod(t->c_str(), &end);
    TBP_RET_CHECK(!t->empty() && end && *end == '\0' && e.timeout_seconds > 0 && e.timeout_seconds <= 1e7,
                  "TBP_DIST_TIMEOUT_S='" << *t << "' is not a number of seconds in (0, 1e7]");
  }
  const auto rank = env("RANK"), world = env("WORLD_SIZE");
  TBP_RET_CHECK(rank.has_value() == world.has_value(),
                (rank ? "RANK is set but WORLD_SIZE is not" : "WORLD_SIZE is set but RANK is not")
                    << ": a distributed launcher sets both (torchrun does)");
  if (!rank) return e;
  TBP_ASSIGN_OR_RETURN(const long w, ParseInteger("WORLD_SIZE", *world, 1, 1 << 20));
  TBP_ASSIGN_OR_RETURN(const long r, ParseInteger("RANK", *rank, 0, w - 1));
  e.world_size = static_cast<int>(w);
  e.rank = static_cast<int>(r);
  e.local_rank = e.rank;
  e.local_world_size = e.world_size;
  if (auto lw = env("LOCAL_WORLD_SIZE")) {
    TBP_ASSIGN_OR_RETURN(const long v, ParseInteger("LOCAL_WORLD_SIZE", *lw, 1, w));
    e.local_world_size = static_cast<int>(v);
  }
  if (auto lr = env("LOCAL_RANK")) {
    TBP_ASSIGN_OR_RETURN(const long v, ParseInteger("LOCAL_RANK", *lr, 0, e.local_world_size - 1));
    e.local_rank = static_cast<int>(v);
  }
  if (!e.distributed()) return e;
  const auto addr = env("MASTER_ADDR"), port = env("MASTER_PORT");
  TBP_RET_CHECK(addr && !addr->empty(),
                "WORLD_SIZE=" << w << " but MASTER_ADDR is not set: the ranks need the store's address");
  TBP_RET_CHECK(port.has_value(), "WORLD_SIZE=" << w << " but MASTER_PORT is not set: the ranks need the store's port");
  TBP_ASSIGN_OR_RETURN(const long p, ParseInteger("MASTER_PORT", *port, 1, 65535));
  e.master_addr = *addr;
  e.master_port = static_cast<int>(p);
  if (auto agent = env("TORCHELASTIC_USE_AGENT_STORE"))
    e.agent_hosts_store = *agent == "True" || *agent == "true" || *agent == "1";
  if (auto restarts = env("TORCHELASTIC_RESTART_COUNT")) {
    TBP_ASSIGN_OR_RETURN(const long v, ParseInteger("TORCHELASTIC_RESTART_COUNT", *restarts, 0, 1 << 20));
    e.restart_count = static_cast<int>(v);
  }
  return e;
}

StatusOr<ShardSpec> ParseShard(const std::string& text) {
  const size_t slash = text.find('/');
  TBP_RET_CHECK(slash != std::string::npos,
                "--shard '" << text << "': expected I/N, e.g. 0/4 for the first of 4 shards");
  TBP_ASSIGN_OR_RETURN(const long n, ParseInteger("--shard's N", text.substr(slash + 1), 1, 1 << 20));
  TBP_ASSIGN_OR_RETURN(const long i, ParseInteger("--shard's I", text.substr(0, slash), 0, n - 1));
  return ShardSpec{static_cast<int>(i), static_cast<int>(n)};
}

}  // namespace tbp::dist
