#include "core/flow_wiring.h"

#include <tbb/flow_graph.h>

#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>

#include "core/profiler.h"

namespace tbp {
namespace {
namespace flow = tbb::flow;
using Broadcast = flow::broadcast_node<EdgeToken>;
}  // namespace

struct FlowWiring::Impl {
  const ValidatedGraph& graph;
  const int max_in_flight;
  const FlowBodies bodies;

  // Declaration order is destruction order, reversed: the source, the limiter and the other
  // nodes go before the graph.
  flow::graph g;
  std::vector<std::vector<std::unique_ptr<Broadcast>>> broadcasts;  // per node, per output port
  std::vector<std::unique_ptr<flow::graph_node>> owned;
  std::unique_ptr<flow::limiter_node<EmissionPtr>> limiter;
  std::unique_ptr<flow::input_node<EmissionPtr>> source;

  Impl(const ValidatedGraph& graph, int max_in_flight, FlowBodies bodies)
      : graph(graph), max_in_flight(max_in_flight), bodies(std::move(bodies)) {}

  std::string Label(int i) const { return "node '" + graph.nodes[i].name + "' (" + graph.nodes[i].type + ")"; }

  // A join of I... inputs into one bundle for `next`; its input ports are appended to `ports`.
  template <size_t... I>
  void AddJoin(std::index_sequence<I...>, std::vector<flow::receiver<EdgeToken>*>* ports,
               flow::receiver<EdgeBundle>& next) {
    using Tuple = std::tuple<std::enable_if_t<(I >= 0), EdgeToken>...>;
    using Join = flow::join_node<Tuple, flow::key_matching<uint64_t>>;
    auto join = std::make_unique<Join>(g, ((void)I, JoinKey{})...);
    auto to_bundle = std::make_unique<flow::function_node<Tuple, EdgeBundle, flow::lightweight>>(
        g, flow::unlimited, [](const Tuple& t) { return EdgeBundle{std::get<I>(t)...}; });
    flow::make_edge(*join, *to_bundle);
    flow::make_edge(*to_bundle, next);
    (ports->push_back(&flow::input_port<I>(*join)), ...);
    owned.push_back(std::move(join));
    owned.push_back(std::move(to_bundle));
  }

  // Receivers for each input port of node `i`, feeding `next`.
  std::vector<flow::receiver<EdgeToken>*> AddInputs(int i, flow::receiver<EdgeBundle>& next) {
    std::vector<flow::receiver<EdgeToken>*> ports;
    const size_t n = graph.nodes[i].contract.inputs().size();
    if (n == 1) {
      auto to_bundle = std::make_unique<flow::function_node<EdgeToken, EdgeBundle, flow::lightweight>>(
          g, flow::unlimited, [](const EdgeToken& t) { return EdgeBundle{t}; });
      flow::make_edge(*to_bundle, next);
      ports.push_back(to_bundle.get());
      owned.push_back(std::move(to_bundle));
      return ports;
    }
    switch (n) {
      case 2: AddJoin(std::make_index_sequence<2>(), &ports, next); break;
      case 3: AddJoin(std::make_index_sequence<3>(), &ports, next); break;
      case 4: AddJoin(std::make_index_sequence<4>(), &ports, next); break;
      case 5: AddJoin(std::make_index_sequence<5>(), &ports, next); break;
      case 6: AddJoin(std::make_index_sequence<6>(), &ports, next); break;
      case 7: AddJoin(std::make_index_sequence<7>(), &ports, next); break;
      case 8: AddJoin(std::make_index_sequence<8>(), &ports, next); break;
      default: throw std::logic_error(Label(i) + " has more than 8 inputs");
    }
    return ports;
  }

  // The sequencer in front of ordered node `i`'s body, behind the gate that keeps fan-outs
  // out of it. Returns the gate: where the node's inputs go.
  flow::receiver<EdgeBundle>* AddOrderedEntry(int i, flow::receiver<EdgeBundle>& body) {
    auto sequencer = std::make_unique<flow::sequencer_node<EdgeBundle>>(
        g, [](const EdgeBundle& bundle) { return static_cast<size_t>(bundle[0].packet->meta.sequence()); });
    flow::make_edge(*sequencer, body);
    using Gate = flow::multifunction_node<EdgeBundle, std::tuple<EdgeBundle>, flow::lightweight>;
    auto gate =
        std::make_unique<Gate>(g, flow::unlimited, [this, i](const EdgeBundle& bundle, Gate::output_ports_type& out) {
          const PacketMeta& meta = bundle[0].packet->meta;
          if (meta.num_parts() <= 1) {
            std::get<0>(out).try_put(bundle);
          } else if (meta.part() == 0) {
            std::get<0>(out).try_put(bodies.fan_out_into_ordered(i, bundle));
          }
        });
    flow::make_edge(flow::output_port<0>(*gate), *sequencer);
    flow::receiver<EdgeBundle>* entry = gate.get();
    owned.push_back(std::move(sequencer));
    owned.push_back(std::move(gate));
    return entry;
  }

  // Node `i`'s body with its concurrency, and the receivers of its input ports.
  std::vector<flow::receiver<EdgeToken>*> AddNode(int i) {
    const BuiltNode& b = graph.nodes[i];
    const size_t concurrency = b.max_concurrency == 0 ? flow::unlimited : b.max_concurrency;
    auto worker = std::make_unique<flow::function_node<EdgeBundle, flow::continue_msg>>(
        g, concurrency, [this, i](const EdgeBundle& bundle) {
          bodies.process(i, bundle);
          return flow::continue_msg();
        });
    flow::receiver<EdgeBundle>* entry = b.contract.ordered() ? AddOrderedEntry(i, *worker) : worker.get();
    std::vector<flow::receiver<EdgeToken>*> ports = AddInputs(i, *entry);
    owned.push_back(std::move(worker));
    return ports;
  }

  // The source behind the limiter of samples in flight, and the node that publishes what it emits.
  void AddSource() {
    source = std::make_unique<flow::input_node<EmissionPtr>>(g, [this](tbb::flow_control& fc) {
      EmissionPtr emission = bodies.source();
      if (!emission) fc.stop();
      return emission;
    });
    limiter = std::make_unique<flow::limiter_node<EmissionPtr>>(g, max_in_flight);
    auto dispatch = std::make_unique<flow::function_node<EmissionPtr, flow::continue_msg>>(
        g, flow::unlimited, [this](const EmissionPtr& e) {
          if (e) Publish(graph.source, e->ports);
          return flow::continue_msg();
        });
    flow::make_edge(*source, *limiter);
    flow::make_edge(*limiter, *dispatch);
    owned.push_back(std::move(dispatch));
  }

  void Build() {
    const int n = static_cast<int>(graph.nodes.size());
    broadcasts.resize(n);
    std::vector<std::vector<flow::receiver<EdgeToken>*>> input_ports(n);
    for (int i = 0; i < n; ++i) {
      for (size_t p = 0; p < graph.nodes[i].contract.outputs().size(); ++p) {
        broadcasts[i].push_back(std::make_unique<Broadcast>(g));
      }
      if (i != graph.source) input_ports[i] = AddNode(i);
    }
    for (int i = 0; i < n; ++i) {
      for (size_t p = 0; p < graph.nodes[i].consumers.size(); ++p) {
        for (const PortRef& c : graph.nodes[i].consumers[p]) {
          flow::make_edge(*broadcasts[i][p], *input_ports[c.node][c.port]);
        }
      }
    }
    AddSource();
  }

  void Publish(int i, const PortPackets& ports) {
    const int64_t now = SteadyNowNs();
    for (size_t p = 0; p < ports.size(); ++p) {
      for (const PacketPtr& packet : ports[p]) broadcasts[i][p]->try_put(EdgeToken{packet, now});
    }
  }
};

FlowWiring::FlowWiring(const ValidatedGraph& graph, int max_in_flight, FlowBodies bodies)
    : impl_(std::make_unique<Impl>(graph, max_in_flight, std::move(bodies))) {}

FlowWiring::~FlowWiring() = default;

void FlowWiring::RunToCompletion() {
  impl_->Build();
  impl_->source->activate();
  impl_->g.wait_for_all();
}

void FlowWiring::Publish(int node, const PortPackets& ports) { impl_->Publish(node, ports); }

void FlowWiring::ReleaseInFlightSlot() { impl_->limiter->decrementer().try_put(flow::continue_msg()); }

}  // namespace tbp
