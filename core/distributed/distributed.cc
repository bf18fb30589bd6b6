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
#include <cstring>
#include <mutex>
#include <sstream>
#include <thread>

namespace tbp::dist {
namespace {

using std::chrono::milliseconds;

constexpr milliseconds kHeartbeatPeriod{500};
// A rank whose counter did not move over this long, while ours did, is gone.
constexpr milliseconds kLostAfter{2500};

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

}  // namespace

struct Distributed::Connection {
  c10::intrusive_ptr<c10d::Store> store;      // the collectives' thread
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;
  c10::intrusive_ptr<c10d::Store> heartbeat_store;  // the heartbeat thread's own connection
  std::mutex heartbeat_mutex;                       // guards heartbeat_store
  std::thread heartbeat;
  std::mutex stop_mutex;
  std::condition_variable stop_cv;
  bool stop = false;
  std::atomic<bool> store_lost{false};
  milliseconds timeout{0};

  void Beat(int rank) {
    std::unique_lock<std::mutex> lock(stop_mutex);
    while (!stop) {
      try {
        std::lock_guard<std::mutex> guard(heartbeat_mutex);
        heartbeat_store->add(HeartbeatKey(rank), 1);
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

std::shared_ptr<Distributed> Distributed::Single() { return std::shared_ptr<Distributed>(new Distributed(LaunchEnvironment{})); }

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
    return FailedPreconditionError(StrCat() << env.Describe() << ": cannot reach the store at " << where << ": " << e.what());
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
    return InternalError(StrCat() << env.Describe() << ": the process group did not form within "
                                          << env.timeout_seconds << " s (store " << where << "): " << e.what());
  }
  Connection* raw = c.get();
  const int rank = env.rank;
  c->heartbeat = std::thread([raw, rank] { raw->Beat(rank); });
  d->connection_ = std::move(c);
  return d;
}

Status Distributed::Failure(const std::string& what, const std::string& error) {
  std::ostringstream m;
  m << what << " failed on rank " << env_.rank << " of " << env_.world_size << ": ";
  Connection& c = *connection_;
  std::vector<int> lost;
  bool store_reachable = !c.store_lost;
  if (store_reachable) {
    try {
      std::lock_guard<std::mutex> guard(c.heartbeat_mutex);
      std::vector<int64_t> before(env_.world_size);
      for (int r = 0; r < env_.world_size; ++r) before[r] = c.heartbeat_store->add(HeartbeatKey(r), 0);
      std::this_thread::sleep_for(kLostAfter);
      for (int r = 0; r < env_.world_size; ++r) {
        if (r != env_.rank && c.heartbeat_store->add(HeartbeatKey(r), 0) == before[r]) lost.push_back(r);
      }
    } catch (const std::exception&) {
      store_reachable = false;
    }
  }
  if (!store_reachable) {
    m << "the store at " << env_.master_addr << ":" << env_.master_port << " is gone ("
      << (env_.agent_hosts_store ? "the torchrun agent hosts it" : "rank 0 hosts it: rank 0 stopped responding") << ")";
  } else if (!lost.empty()) {
    for (size_t i = 0; i < lost.size(); ++i) m << (i ? ", " : "") << "rank " << lost[i];
    m << (lost.size() == 1 ? " stopped" : " stopped") << " responding (no heartbeat for "
      << std::chrono::duration<double>(kLostAfter).count() << " s)";
  } else {
    m << "every rank is still alive";
  }
  m << "; c10d: " << error;
  return InternalError(m.str());
}

namespace {

// Waits for `work` and turns its failure into the message the caller names.
std::string WaitFor(const c10::intrusive_ptr<c10d::Work>& work, milliseconds timeout) {
  try {
    work->wait(timeout);
    return {};
  } catch (const std::exception& e) {
    std::string message = e.what();
    if (const size_t newline = message.find('\n'); newline != std::string::npos) message.resize(newline);
    return message.empty() ? "unknown error" : message;
  }
}

}  // namespace

Status Distributed::AllReduceSum(std::vector<at::Tensor>& tensors, const std::string& what) {
  if (!distributed() || tensors.empty()) return OkStatus();
  for (const at::Tensor& t : tensors) {
    TBP_RET_CHECK(t.defined() && t.device().is_cpu() && t.is_contiguous(), what << ": all-reduce needs contiguous CPU tensors");
  }
  for (at::Tensor& t : tensors) {
    std::vector<at::Tensor> one{t};
    std::string error;
    try {
      error = WaitFor(connection_->group->allreduce(one), connection_->timeout);
    } catch (const std::exception& e) {
      error = e.what();
    }
    if (!error.empty()) return Failure(what, error);
  }
  return OkStatus();
}

Status Distributed::AllReduceSum(at::Tensor& tensor, const std::string& what) {
  std::vector<at::Tensor> one{tensor};
  return AllReduceSum(one, what);
}

Status Distributed::Broadcast(std::vector<at::Tensor>& tensors, int root, const std::string& what) {
  if (!distributed() || tensors.empty()) return OkStatus();
  for (at::Tensor& t : tensors) {
    TBP_RET_CHECK(t.defined() && t.device().is_cpu() && t.is_contiguous(), what << ": broadcast needs contiguous CPU tensors");
    std::vector<at::Tensor> one{t};
    c10d::BroadcastOptions options;
    options.rootRank = root;
    std::string error;
    try {
      error = WaitFor(connection_->group->broadcast(one, options), connection_->timeout);
    } catch (const std::exception& e) {
      error = e.what();
    }
    if (!error.empty()) return Failure(what, error);
  }
  return OkStatus();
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
  std::vector<std::string> values(world_size());
  const std::string base = "tbp/gather/" + key + "/";
  try {
    connection_->store->set(base + std::to_string(rank()), Bytes(value));
    for (int r = 0; r < world_size(); ++r) {
      const std::string k = base + std::to_string(r);
      connection_->store->wait({k}, connection_->timeout);
      values[r] = String(connection_->store->get(k));
    }
  } catch (const std::exception& e) {
    std::string message = e.what();
    if (const size_t newline = message.find('\n'); newline != std::string::npos) message.resize(newline);
    return Failure("exchanging '" + key + "' through the store", message);
  }
  return values;
}

void ThrowIfError(const Status& status) {
  if (!status.ok()) throw std::runtime_error(status.message());
}

}  // namespace tbp::dist
