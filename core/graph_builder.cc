#include "core/graph_builder.h"

#include <algorithm>
#include <map>
#include <mutex>
#include <optional>
#include <regex>
#include <set>

#include "core/device.h"
#include "core/graph_config.h"
#include "core/old_config_fields.h"
#include "core/port_type_check.h"

namespace tbp {
namespace {

// The registered graph checks, by name (a name registered twice keeps its first check: a
// library loaded twice registers the same rules).
class GraphCheckList {
 public:
  void Add(const std::string& name, GraphCheck check) {
    std::lock_guard<std::mutex> lock(mutex_);
    checks_.emplace(name, std::move(check));
  }
  std::vector<std::pair<std::string, GraphCheck>> All() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return {checks_.begin(), checks_.end()};
  }

 private:
  mutable std::mutex mutex_;
  std::map<std::string, GraphCheck> checks_;
};

GraphCheckList& GraphChecks() {
  static GraphCheckList* list = new GraphCheckList;  // never destroyed: used at static init and exit
  return *list;
}

struct StreamEnds {
  std::vector<PortRef> producers;
  std::vector<PortRef> consumers;
};

bool ParseStreamEntry(const std::string& entry, std::string* tag, std::string* stream) {
  static const std::regex kPattern("^([A-Z][A-Z0-9_]*):([a-z][a-z0-9_]*)$");
  std::smatch m;
  if (!std::regex_match(entry, m, kPattern)) return false;
  *tag = m[1];
  *stream = m[2];
  return true;
}

std::string Tags(const std::vector<PortSpec>& ports) {
  std::string s;
  for (const auto& p : ports) s += (s.empty() ? "" : ", ") + p.tag;
  return s.empty() ? "none" : s;
}

// Fills node.input_streams / output_streams from the config entries.
void BindPorts(const NodeConfig& config, bool inputs, BuiltNode* node, std::vector<std::string>* problems) {
  const auto& ports = inputs ? node->contract.inputs() : node->contract.outputs();
  const auto& entries = inputs ? config.input_stream() : config.output_stream();
  const char* field = inputs ? "input_stream" : "output_stream";
  auto& bound = inputs ? node->input_streams : node->output_streams;
  bound.assign(ports.size(), "");
  for (const std::string& entry : entries) {
    std::string tag, stream;
    if (!ParseStreamEntry(entry, &tag, &stream)) {
      problems->push_back(StrCat() << "node '" << node->name << "' " << field << " '" << entry
                                   << "': expected \"TAG:stream\" (TAG upper case, stream lower case)");
      continue;
    }
    const int index = inputs ? node->contract.InputIndex(tag) : node->contract.OutputIndex(tag);
    if (index < 0) {
      problems->push_back(StrCat() << "node '" << node->name << "' " << field << " '" << entry << "': " << node->type
                                   << " has no " << (inputs ? "input" : "output") << " port " << tag
                                   << " (ports: " << Tags(ports) << ")");
      continue;
    }
    if (!bound[index].empty()) {
      problems->push_back(StrCat() << "node '" << node->name << "' " << field << ": port " << tag
                                   << " is connected twice");
      continue;
    }
    bound[index] = stream;
  }
  for (size_t i = 0; i < ports.size(); ++i) {
    if (bound[i].empty()) {
      problems->push_back(StrCat() << "node '" << node->name << "' " << field << ": port " << ports[i].tag << " ("
                                   << ports[i].type << ") is not connected");
    }
  }
}

// Topological order by Kahn's algorithm; on a cycle, names one.
Status SortTopologically(const std::vector<BuiltNode>& nodes, std::vector<int>* order) {
  const int n = static_cast<int>(nodes.size());
  std::vector<int> indegree(n, 0);
  std::vector<std::set<int>> successors(n);
  for (int i = 0; i < n; ++i) {
    for (const PortRef& src : nodes[i].sources) {
      if (src.node >= 0 && successors[src.node].insert(i).second) ++indegree[i];
    }
  }
  std::vector<int> ready;
  for (int i = n - 1; i >= 0; --i)
    if (indegree[i] == 0) ready.push_back(i);
  while (!ready.empty()) {
    const int i = ready.back();
    ready.pop_back();
    order->push_back(i);
    for (int s : successors[i])
      if (--indegree[s] == 0) ready.push_back(s);
  }
  if (static_cast<int>(order->size()) == n) return OkStatus();
  // Walk back from any node left on the cycle until a node repeats.
  int start = 0;
  while (indegree[start] == 0) ++start;
  std::vector<int> path;
  std::map<int, size_t> seen;
  int cur = start;
  while (!seen.count(cur)) {
    seen[cur] = path.size();
    path.push_back(cur);
    for (const PortRef& src : nodes[cur].sources) {
      if (src.node >= 0 && indegree[src.node] > 0) {
        cur = src.node;
        break;
      }
    }
  }
  std::string cycle;
  for (size_t k = path.size(); k-- > seen[cur];) cycle += "'" + nodes[path[k]].name + "' -> ";
  cycle += "'" + nodes[path.back()].name + "'";
  return InvalidArgumentError("graph has a cycle: " + cycle);
}

// Contract combinations the runtime does not support.
void CheckContract(const BuiltNode& node, std::vector<std::string>* problems) {
  if (node.contract.ordered() && node.contract.gathers_parts()) {
    problems->push_back(StrCat() << "node '" << node.name << "': " << node.type
                                 << " is both ordered and gathering parts, which is not supported");
  }
  if (node.contract.inputs().size() > 8) {
    problems->push_back(StrCat() << "node '" << node.name << "': " << node.type << " has "
                                 << node.contract.inputs().size() << " inputs; at most 8 are supported");
  }
}

// Whether the config's options (if any) are of the type the contract declares.
bool OptionsTypeMatches(const NodeConfig& nc, const BuiltNode& node, std::vector<std::string>* problems) {
  if (!nc.has_options()) return true;
  const std::string expected = node.contract.options_type();
  const std::string& url = nc.options().type_url();
  const std::string got = url.substr(url.rfind('/') + 1);
  if (expected.empty()) {
    problems->push_back(StrCat() << "node '" << node.name << "' field options: " << node.type
                                 << " takes no options, got " << got);
    return false;
  }
  if (got != expected) {
    problems->push_back(StrCat() << "node '" << node.name << "' field options: type " << got << ", but " << node.type
                                 << " takes " << expected);
    return false;
  }
  return true;
}

// node.options: the config's, or the declared type's defaults when the config sets none.
void UnpackOptions(const NodeConfig& nc, BuiltNode* node, std::vector<std::string>* problems) {
  if (node->contract.options_type().empty()) return;
  auto options = UnpackNodeOptions(nc);
  if (!options.ok()) {
    problems->push_back(options.status().message());
  } else {
    node->options = std::shared_ptr<const google::protobuf::Message>(std::move(options).value());
  }
}

// node.max_concurrency: the contract's, or the config's where the contract allows it.
void ResolveConcurrency(const NodeConfig& nc, BuiltNode* node, std::vector<std::string>* problems) {
  // Ordered nodes are serial whatever the contract says afterwards: the sequencer's order
  // holds only for one body at a time.
  node->max_concurrency = node->contract.ordered() ? NodeContract::kSerial : node->contract.max_concurrency();
  if (!nc.has_max_concurrency()) return;
  const int want = nc.max_concurrency();
  if (want < 0) {
    problems->push_back(StrCat() << "node '" << node->name << "' field max_concurrency: must be >= 0");
  } else if (node->max_concurrency == NodeContract::kSerial && want != 1) {
    problems->push_back(StrCat() << "node '" << node->name << "' field max_concurrency: " << node->type << " is "
                                 << node->contract.ConcurrencyText() << " and cannot run "
                                 << (want == 0 ? "unlimited" : std::to_string(want)) << " at once");
  } else {
    node->max_concurrency = want;
  }
}

// The node type, options and concurrency of one config entry; nullopt (with the problem
// recorded) when the entry cannot become a node at all.
std::optional<BuiltNode> BuildNode(const NodeConfig& nc, std::set<std::string>* names,
                                   std::vector<std::string>* problems) {
  if (nc.name().empty()) {
    problems->push_back(StrCat() << "a node of type '" << nc.type() << "' has no name");
    return std::nullopt;
  }
  if (!names->insert(nc.name()).second) {
    problems->push_back(StrCat() << "node name '" << nc.name() << "' is used twice");
    return std::nullopt;
  }
  const NodeTypeInfo* info = NodeRegistry::Global().Find(nc.type());
  if (info == nullptr) {
    std::string known;
    for (const auto& n : NodeRegistry::Global().Names()) known += (known.empty() ? "" : ", ") + n;
    problems->push_back(StrCat() << "node '" << nc.name() << "': unknown node type '" << nc.type()
                                 << "' (registered: " << known << ")");
    return std::nullopt;
  }
  BuiltNode node;
  node.name = nc.name();
  node.type = nc.type();
  node.contract = info->contract();
  node.factory = info->factory;
  const bool options_typed = OptionsTypeMatches(nc, node, problems);
  CheckContract(node, problems);
  if (options_typed) UnpackOptions(nc, &node, problems);
  ResolveConcurrency(nc, &node, problems);
  BindPorts(nc, /*inputs=*/true, &node, problems);
  BindPorts(nc, /*inputs=*/false, &node, problems);
  return node;
}

// Links each consumer port to its stream's producer, checking that every stream has exactly
// one producer, at least one consumer, and matching port types.
void ConnectStreams(std::vector<BuiltNode>* nodes_ptr, std::vector<std::string>* problems) {
  std::vector<BuiltNode>& nodes = *nodes_ptr;
  std::map<std::string, StreamEnds> streams;
  for (int i = 0; i < static_cast<int>(nodes.size()); ++i) {
    for (int p = 0; p < static_cast<int>(nodes[i].output_streams.size()); ++p) {
      if (!nodes[i].output_streams[p].empty()) streams[nodes[i].output_streams[p]].producers.push_back({i, p});
    }
    for (int p = 0; p < static_cast<int>(nodes[i].input_streams.size()); ++p) {
      if (!nodes[i].input_streams[p].empty()) streams[nodes[i].input_streams[p]].consumers.push_back({i, p});
    }
    nodes[i].sources.assign(nodes[i].input_streams.size(), PortRef{});
    nodes[i].consumers.assign(nodes[i].output_streams.size(), {});
  }
  for (auto& [stream, ends] : streams) {
    if (ends.producers.size() > 1) {
      problems->push_back(StrCat() << "stream '" << stream << "' is produced by both node '"
                                   << nodes[ends.producers[0].node].name << "' and node '"
                                   << nodes[ends.producers[1].node].name << "'");
      continue;
    }
    if (ends.producers.empty()) {
      for (const PortRef& c : ends.consumers) {
        problems->push_back(StrCat() << "node '" << nodes[c.node].name << "' input_stream '"
                                     << nodes[c.node].contract.inputs()[c.port].tag << ":" << stream
                                     << "': no node produces stream '" << stream << "'");
      }
      continue;
    }
    const PortRef prod = ends.producers[0];
    if (ends.consumers.empty()) {
      problems->push_back(StrCat() << "node '" << nodes[prod.node].name << "' output_stream '"
                                   << nodes[prod.node].contract.outputs()[prod.port].tag << ":" << stream
                                   << "': no node consumes stream '" << stream << "'");
      continue;
    }
    const PortSpec& out = nodes[prod.node].contract.outputs()[prod.port];
    for (const PortRef& c : ends.consumers) {
      const PortSpec& in = nodes[c.node].contract.inputs()[c.port];
      if (in.type != out.type && in.type != kAnyType) {
        problems->push_back(StrCat() << "stream '" << stream << "': node '" << nodes[prod.node].name << "' output "
                                     << out.tag << " is " << out.type << ", but node '" << nodes[c.node].name
                                     << "' input " << in.tag << " expects " << in.type);
        continue;
      }
      nodes[c.node].sources[c.port] = prod;
      nodes[prod.node].consumers[prod.port].push_back(c);
    }
  }
}

// The executor's numbers: thread counts 0 (automatic) or more, at least one sample in flight.
// Refused rather than clamped, so that a typo cannot silently change how a run is scheduled;
// the device must resolve, and BF16 needs a CUDA device.
void CheckExecutor(const ExecutorConfig& e, std::vector<std::string>* problems) {
  if (e.num_threads() < 0)
    problems->push_back(StrCat() << "executor.num_threads must be >= 0 (0 = all cores), got " << e.num_threads());
  if (e.intra_op_threads() < 0) {
    problems->push_back(StrCat() << "executor.intra_op_threads must be >= 0 (0 = automatic), got "
                                 << e.intra_op_threads());
  }
  if (e.max_in_flight() < 1) {
    problems->push_back(StrCat() << "executor.max_in_flight must be at least 1, got " << e.max_in_flight());
  }
  StatusOr<c10::Device> device = ResolveDevice(e.device());
  if (!device.ok()) {
    problems->push_back(device.status().message());
  } else if (e.precision() == BF16 && !device->is_cuda()) {
    // Refused rather than run in FP32 under BF16's name, or emulated at a fraction of FP32's speed.
    problems->push_back("executor.precision BF16 runs on a CUDA device only (executor.device '" + e.device() +
                        "'): the CPU's BF16 path is not built (docs/gpu.md, Precision)");
  }
}

// Exactly one node without inputs (checked only once everything else is consistent, since a
// broken wiring miscounts sources).
void CheckOneSource(const std::vector<BuiltNode>& nodes, std::vector<std::string>* problems) {
  std::vector<std::string> source_names;
  for (const auto& n : nodes) {
    if (n.contract.is_source()) source_names.push_back(n.name);
  }
  if (!problems->empty() || source_names.size() == 1) return;
  std::string list;
  for (const auto& s : source_names) list += (list.empty() ? "" : ", ") + s;
  problems->push_back(StrCat() << "graph has " << source_names.size() << " source nodes"
                               << (list.empty() ? "" : " (" + list + ")")
                               << "; exactly one node without inputs is required");
}

// The nodes in topological order, their port references renumbered to match.
StatusOr<ValidatedGraph> InTopologicalOrder(const GraphConfig& config, std::vector<BuiltNode> nodes) {
  std::vector<int> order;
  TBP_RETURN_IF_ERROR(SortTopologically(nodes, &order));
  std::vector<int> position(nodes.size());
  for (size_t k = 0; k < order.size(); ++k) position[order[k]] = static_cast<int>(k);

  ValidatedGraph graph;
  graph.config = config;
  for (int old : order) {
    BuiltNode node = std::move(nodes[old]);
    for (PortRef& r : node.sources) r.node = position[r.node];
    for (auto& list : node.consumers) {
      for (PortRef& r : list) r.node = position[r.node];
    }
    graph.nodes.push_back(std::move(node));
  }
  for (int i = 0; i < static_cast<int>(graph.nodes.size()); ++i) {
    if (graph.nodes[i].contract.is_source()) graph.source = i;
    if (graph.nodes[i].contract.is_sink()) graph.sinks.push_back(i);
  }
  return graph;
}

}  // namespace

// Every problem of the config is collected before failing, so one run of `tbp run` lists them
// all; the graph is ordered only once it is consistent.
StatusOr<ValidatedGraph> BuildGraph(const GraphConfig& given) {
  GraphConfig config = given;
  TBP_RETURN_IF_ERROR(AdoptOldTypeField(&config, "graph '" + given.name() + "'"));
  std::vector<std::string> problems;
  std::vector<BuiltNode> nodes;
  std::set<std::string> names;
  for (const NodeConfig& nc : config.node()) {
    if (std::optional<BuiltNode> node = BuildNode(nc, &names, &problems)) nodes.push_back(std::move(*node));
  }
  ConnectStreams(&nodes, &problems);
  CheckOneSource(nodes, &problems);
  CheckExecutor(config.executor(), &problems);
  if (!problems.empty()) {
    std::string all;
    for (const auto& p : problems) all += (all.empty() ? "" : "\n") + p;
    return InvalidArgumentError(all);
  }
  TBP_ASSIGN_OR_RETURN(ValidatedGraph graph, InTopologicalOrder(config, std::move(nodes)));
  // The tensor types along every stream, then the option rules: both lists in one error.
  std::vector<std::string> type_problems;
  ResolveAndCheckTensorTypes(&graph, &type_problems);
  std::string disagreements;
  for (const auto& p : type_problems) disagreements += (disagreements.empty() ? "" : "\n") + p;
  for (const auto& [name, check] : GraphChecks().All()) {
    if (Status s = check(graph); !s.ok()) disagreements += (disagreements.empty() ? "" : "\n") + s.message();
  }
  if (!disagreements.empty()) return InvalidArgumentError(disagreements);
  return graph;
}

bool RegisterGraphCheck(const std::string& name, GraphCheck check) {
  GraphChecks().Add(name, std::move(check));
  return true;
}

std::vector<int> DownstreamNodes(const ValidatedGraph& graph, int from) {
  std::vector<bool> seen(graph.nodes.size(), false);
  std::vector<int> stack = {from}, found;
  while (!stack.empty()) {
    const int at = stack.back();
    stack.pop_back();
    for (const auto& port : graph.nodes[at].consumers) {
      for (const PortRef& consumer : port) {
        if (seen[consumer.node]) continue;
        seen[consumer.node] = true;
        found.push_back(consumer.node);
        stack.push_back(consumer.node);
      }
    }
  }
  std::sort(found.begin(), found.end());
  return found;
}

}  // namespace tbp
