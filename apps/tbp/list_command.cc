// `tbp list [--plugin P]...`: every registered node type with its contract, and every
// implementation of every interface with its options (fields, types, defaults); a node type
// that owns weights names its model part.
#include <google/protobuf/descriptor.h>

#include <iostream>

#include "apps/tbp/commands.h"
#include "core/graph_config.h"
#include "core/plugin_loader.h"
#include "core/registry.h"
#include "model/model_part.h"

namespace tbp::app {
namespace {

void PrintOptionFields(const google::protobuf::Message* prototype, const std::string& indent) {
  if (prototype == nullptr) return;
  const auto* d = prototype->GetDescriptor();
  for (int i = 0; i < d->field_count(); ++i) {
    const auto* f = d->field(i);
    std::string type = f->cpp_type() == google::protobuf::FieldDescriptor::CPPTYPE_MESSAGE
                           ? f->message_type()->full_name()
                           : f->type_name();
    std::cout << indent << (f->is_repeated() ? "repeated " : "") << type << " " << f->name();
    if (f->has_default_value()) {
      std::string value;
      switch (f->cpp_type()) {
        case google::protobuf::FieldDescriptor::CPPTYPE_STRING: value = "\"" + f->default_value_string() + "\""; break;
        case google::protobuf::FieldDescriptor::CPPTYPE_ENUM: value = f->default_value_enum()->name(); break;
        case google::protobuf::FieldDescriptor::CPPTYPE_BOOL: value = f->default_value_bool() ? "true" : "false"; break;
        case google::protobuf::FieldDescriptor::CPPTYPE_DOUBLE:
          value = std::to_string(f->default_value_double());
          break;
        case google::protobuf::FieldDescriptor::CPPTYPE_FLOAT: value = std::to_string(f->default_value_float()); break;
        case google::protobuf::FieldDescriptor::CPPTYPE_INT32: value = std::to_string(f->default_value_int32()); break;
        case google::protobuf::FieldDescriptor::CPPTYPE_INT64: value = std::to_string(f->default_value_int64()); break;
        case google::protobuf::FieldDescriptor::CPPTYPE_UINT32:
          value = std::to_string(f->default_value_uint32());
          break;
        case google::protobuf::FieldDescriptor::CPPTYPE_UINT64:
          value = std::to_string(f->default_value_uint64());
          break;
        default: break;
      }
      if (!value.empty()) std::cout << " = " << value;
    }
    std::cout << "\n";
  }
}

// A port's line, and for a port of tensors its declared types (core/port_types.h): symbols
// take their sizes from the node's options when a graph is built.
void PrintPorts(const char* kind, const std::vector<PortSpec>& ports) {
  for (const auto& p : ports) {
    std::cout << "    " << kind << " " << p.tag << " : " << p.type;
    if (!p.doc.empty()) std::cout << "  (" << p.doc << ")";
    std::cout << "\n";
    if (!p.tensors.empty()) std::cout << "          " << p.tensors << "\n";
  }
}

}  // namespace

void AddListCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("list", "List registered node types and implementations");
  static std::vector<std::string> plugins;
  cmd->add_option("--plugin", plugins, "Also load these plugin libraries first");
  cmd->callback([exit_code] {
    for (const auto& p : plugins) {
      auto loaded = LoadPlugin(p, DefaultPluginDirs());
      if (!loaded.ok()) {
        std::cerr << "tbp list: " << loaded.status().message() << "\n";
        *exit_code = 2;
        return;
      }
    }
    std::cout << "Node types:\n";
    for (const auto& name : NodeRegistry::Global().Names()) {
      const NodeTypeInfo* info = NodeRegistry::Global().Find(name);
      const NodeContract c = info->contract();
      std::cout << "  " << name << "  [" << c.ConcurrencyText() << (c.gathers_parts() ? ", gathers parts" : "") << "; "
                << info->origin << "]\n";
      if (!c.doc().empty()) std::cout << "    " << c.doc() << "\n";
      if (const model::ModelPartInfo* part = model::ModelPartRegistry::Global().Find(name)) {
        std::cout << "    model part " << part->part << " (its checkpoint prefix; trained by tbp train)\n";
      }
      PrintPorts("in ", c.inputs());
      PrintPorts("out", c.outputs());
      if (c.options_prototype() != nullptr) {
        std::cout << "    options " << c.options_type() << ":\n";
        PrintOptionFields(c.options_prototype(), "      ");
      }
    }
    std::cout << "\nImplementations:\n";
    for (const ImplementationInfo* impl : ImplementationRegistry::Global().List()) {
      std::cout << "  " << impl->interface << " / " << impl->name << "  [" << impl->origin << "]\n";
      if (!impl->doc.empty()) std::cout << "    " << impl->doc << "\n";
      if (impl->options_prototype != nullptr) {
        std::cout << "    impl_options " << impl->options_prototype->GetDescriptor()->full_name() << ":\n";
        PrintOptionFields(impl->options_prototype, "      ");
      }
    }
  });
}

}  // namespace tbp::app
