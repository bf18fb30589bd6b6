#include "core/graph_config.h"

#include <google/protobuf/any.pb.h>
#include <google/protobuf/descriptor.h>
#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/old_config_fields.h"
#include "core/plugin_loader.h"
#include "core/registry.h"

namespace tbp {
namespace fs = std::filesystem;
using google::protobuf::Descriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::Message;

namespace {

// Lines [first, last] (0-based) of each top-level `node { ... }` block and its name, so a
// parse error can say which node it is in.
struct NodeSpan {
  int first_line = 0;
  int last_line = 0;
  std::string name;
};

std::vector<NodeSpan> FindNodeSpans(const std::string& text) {
  std::vector<NodeSpan> spans;
  int line = 0, depth = 0;
  bool in_node = false, expect_name_value = false;
  std::string last_ident;
  NodeSpan current;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n') {
      ++line;
      continue;
    }
    if (c == '#') {  // comment to end of line
      while (i + 1 < text.size() && text[i + 1] != '\n') ++i;
      continue;
    }
    if (c == '"' || c == '\'') {
      std::string literal;
      for (++i; i < text.size() && text[i] != c; ++i) {
        if (text[i] == '\\' && i + 1 < text.size()) ++i;
        if (text[i] == '\n') ++line;
        literal += text[i];
      }
      if (in_node && depth == 1 && expect_name_value) current.name = literal;
      expect_name_value = false;
      continue;
    }
    if (std::isalpha(static_cast<unsigned char>(c)) || c == '_') {
      size_t j = i;
      while (j < text.size() && (std::isalnum(static_cast<unsigned char>(text[j])) || text[j] == '_')) ++j;
      last_ident = text.substr(i, j - i);
      expect_name_value = false;
      i = j - 1;
      continue;
    }
    if (c == ':' && in_node && depth == 1 && last_ident == "name") {
      expect_name_value = true;
      continue;
    }
    if (c == '{' || c == '<') {
      if (depth == 0 && last_ident == "node") {
        in_node = true;
        current = NodeSpan{line, line, ""};
      }
      ++depth;
      last_ident.clear();
      continue;
    }
    if (c == '}' || c == '>') {
      --depth;
      if (depth == 0 && in_node) {
        current.last_line = line;
        spans.push_back(current);
        in_node = false;
      }
      last_ident.clear();
    }
  }
  return spans;
}

class CollectingErrors : public google::protobuf::io::ErrorCollector {
 public:
  void AddError(int line, int column, const std::string& message) override {
    errors.push_back({line, column, message});
  }
  void AddWarning(int, int, const std::string&) override {}
  struct Entry {
    int line, column;
    std::string message;
  };
  std::vector<Entry> errors;
};

std::string DescribeParseErrors(const CollectingErrors& errors, const std::string& text, const std::string& filename) {
  const auto spans = FindNodeSpans(text);
  std::string out;
  for (const auto& e : errors.errors) {
    std::string where;
    for (const auto& span : spans) {
      if (e.line >= span.first_line && e.line <= span.last_line) {
        where = "node '" + (span.name.empty() ? "<unnamed>" : span.name) + "': ";
      }
    }
    out += StrCat() << (out.empty() ? "" : "\n") << filename << ":" << e.line + 1 << ":" << e.column + 1 << ": "
                    << where << e.message;
  }
  return out;
}

StatusOr<std::string> ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError(StrCat() << "cannot read graph config '" << path << "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const Message* OptionsPrototypeFor(const std::string& node_type) {
  const NodeTypeInfo* info = NodeRegistry::Global().Find(node_type);
  return info ? info->contract().options_prototype() : nullptr;
}

const Message* PrototypeForTypeUrl(const std::string& url) {
  const std::string name = url.substr(url.rfind('/') + 1);
  const Descriptor* d = google::protobuf::DescriptorPool::generated_pool()->FindMessageTypeByName(name);
  return d ? google::protobuf::MessageFactory::generated_factory()->GetPrototype(d) : nullptr;
}

// Merges `overlay` into `base` field by field, replacing (not appending) repeated fields.
// A google.protobuf.Any field (e.g. TemporalModelOptions.impl_options) holding the same type
// on both sides merges the same way, unpacked; holding another type it is replaced whole,
// because Any's proto3 `value` would otherwise keep the base's bytes under the overlay's
// type whenever the overlay's message is empty.
void MergeReplacingRepeated(const Message& overlay, Message* base) {
  const auto* reflection = overlay.GetReflection();
  std::vector<const FieldDescriptor*> fields;
  reflection->ListFields(overlay, &fields);
  std::unique_ptr<Message> rest(overlay.New());
  rest->CopyFrom(overlay);
  for (const FieldDescriptor* f : fields) {
    if (f->is_repeated()) base->GetReflection()->ClearField(base, f);
    if (f->is_repeated() || f->type() != FieldDescriptor::TYPE_MESSAGE ||
        f->message_type()->full_name() != "google.protobuf.Any") {
      continue;
    }
    const auto& over_any = static_cast<const google::protobuf::Any&>(reflection->GetMessage(overlay, f));
    auto* base_any = static_cast<google::protobuf::Any*>(base->GetReflection()->MutableMessage(base, f));
    const Message* prototype = PrototypeForTypeUrl(over_any.type_url());
    if (base_any->type_url() == over_any.type_url() && prototype != nullptr) {
      std::unique_ptr<Message> merged(prototype->New()), patch(prototype->New());
      if (merged->ParseFromString(base_any->value()) && patch->ParseFromString(over_any.value())) {
        MergeReplacingRepeated(*patch, merged.get());
        base_any->PackFrom(*merged);
      } else {
        base_any->CopyFrom(over_any);
      }
    } else {
      base_any->CopyFrom(over_any);
    }
    rest->GetReflection()->ClearField(rest.get(), f);
  }
  base->MergeFrom(*rest);
}

std::string FieldNames(const Descriptor* d) {
  std::string names;
  for (int i = 0; i < d->field_count(); ++i) names += (i ? ", " : "") + d->field(i)->name();
  return names;
}

// Sets `path` (dot separated) in `message` to the text-format `value`.
Status SetField(Message* message, const std::vector<std::string>& path, const std::string& value,
                const std::string& context) {
  Message* target = message;
  for (size_t k = 0; k < path.size(); ++k) {
    const Descriptor* d = target->GetDescriptor();
    const FieldDescriptor* f = d->FindFieldByName(path[k]);
    if (f == nullptr) {
      return InvalidArgumentError(StrCat() << context << ": " << d->full_name() << " has no field '" << path[k]
                                           << "' (fields: " << FieldNames(d) << ")");
    }
    if (k + 1 < path.size()) {
      if (f->cpp_type() != FieldDescriptor::CPPTYPE_MESSAGE || f->is_repeated()) {
        return InvalidArgumentError(StrCat()
                                    << context << ": field '" << path[k] << "' is not a single message, cannot set '"
                                    << path[k + 1] << "' inside it");
      }
      target = target->GetReflection()->MutableMessage(target, f);
      continue;
    }
    std::string text = value;
    const bool quoted = !text.empty() && (text.front() == '"' || text.front() == '\'');
    const bool list = !text.empty() && text.front() == '[';
    if (f->cpp_type() == FieldDescriptor::CPPTYPE_STRING && !quoted && !(f->is_repeated() && list)) {
      std::string escaped;
      for (char c : text) {
        if (c == '"' || c == '\\') escaped += '\\';
        escaped += c;
      }
      text = "\"" + escaped + "\"";
    }
    target->GetReflection()->ClearField(target, f);
    CollectingErrors errors;
    google::protobuf::TextFormat::Parser parser;
    parser.RecordErrorsTo(&errors);
    if (!parser.MergeFromString(f->name() + ": " + text, target)) {
      std::string why = errors.errors.empty() ? "does not parse" : errors.errors[0].message;
      return InvalidArgumentError(StrCat() << context << ": value '" << value << "' is not valid for field '"
                                           << f->name() << "' (" << f->type_name() << "): " << why);
    }
  }
  return OkStatus();
}

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> parts;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      parts.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  parts.push_back(cur);
  return parts;
}

}  // namespace

Status AdoptOldTypeField(GraphConfig* config, const std::string& where) {
  for (NodeConfig& node : *config->mutable_node()) {
    if (!node.has_node()) continue;
    TBP_RET_CHECK(!node.has_type() || node.type() == node.node(),
                  where << ": node '" << node.name() << "' sets type \"" << node.type()
                        << "\" and, under its old name, node \"" << node.node() << "\"; keep one");
    node.set_type(node.node());
    node.clear_node();
  }
  return OkStatus();
}

StatusOr<GraphConfig> ParseGraphText(const std::string& text, const std::string& filename) {
  GraphConfig config;
  CollectingErrors errors;
  google::protobuf::TextFormat::Parser parser;
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(text, &config)) {
    return InvalidArgumentError(DescribeParseErrors(errors, text, filename));
  }
  TBP_RETURN_IF_ERROR(AdoptOldTypeField(&config, filename));
  return config;
}

StatusOr<GraphConfig> LoadGraphFile(const std::string& path) {
  TBP_ASSIGN_OR_RETURN(const std::string text, ReadFile(path));
  return ParseGraphText(text, path);
}

StatusOr<std::vector<std::string>> ScanPluginPaths(const std::string& text, const std::string& filename) {
  // Cut out the top-level `plugin { ... }` blocks and parse only those: the rest may hold
  // option blocks of types that no plugin has registered yet.
  std::string kept;
  int depth = 0;
  size_t block_start = std::string::npos;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '#') {
      while (i < text.size() && text[i] != '\n') ++i;
      if (block_start == std::string::npos) kept += '\n';  // keep line numbers
      continue;
    }
    if (c == '"' || c == '\'') {
      for (++i; i < text.size() && text[i] != c; ++i) {
        if (text[i] == '\\') ++i;
      }
      continue;
    }
    if (c == '\n' && block_start == std::string::npos) kept += '\n';
    if (c == '{') {
      if (depth++ == 0) {
        size_t j = i;  // the identifier before the brace, skipping blanks and ':'
        while (j > 0 && (std::isspace(static_cast<unsigned char>(text[j - 1])) || text[j - 1] == ':')) --j;
        size_t k = j;
        while (k > 0 && (std::isalnum(static_cast<unsigned char>(text[k - 1])) || text[k - 1] == '_')) --k;
        if (text.compare(k, j - k, "plugin") == 0 && j - k == 6) block_start = k;
      }
    } else if (c == '}' && --depth == 0 && block_start != std::string::npos) {
      kept += text.substr(block_start, i + 1 - block_start);
      block_start = std::string::npos;
    }
  }
  GraphConfig plugins_only;
  CollectingErrors errors;
  google::protobuf::TextFormat::Parser parser;
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(kept, &plugins_only)) {
    return InvalidArgumentError(DescribeParseErrors(errors, kept, filename));
  }
  std::vector<std::string> paths;
  for (const auto& p : plugins_only.plugin()) paths.push_back(p.path());
  return paths;
}

StatusOr<std::unique_ptr<Message>> UnpackNodeOptions(const NodeConfig& node) {
  const Message* prototype = nullptr;
  if (node.has_options()) {
    prototype = PrototypeForTypeUrl(node.options().type_url());
    if (prototype == nullptr) {
      return NotFoundError(StrCat() << "node '" << node.name() << "': options type '" << node.options().type_url()
                                    << "' is not known");
    }
  } else {
    prototype = OptionsPrototypeFor(node.type());
  }
  if (prototype == nullptr) return std::unique_ptr<Message>();
  std::unique_ptr<Message> message(prototype->New());
  if (node.has_options() && !node.options().UnpackTo(message.get())) {
    return InvalidArgumentError(StrCat() << "node '" << node.name() << "': options of type "
                                         << prototype->GetDescriptor()->full_name() << " do not parse");
  }
  return message;
}

Status MergeOverlay(GraphConfig* base, const GraphConfig& given_overlay) {
  TBP_RETURN_IF_ERROR(AdoptOldTypeField(base, "base graph"));
  GraphConfig overlay = given_overlay;
  TBP_RETURN_IF_ERROR(AdoptOldTypeField(&overlay, "overlay"));
  if (overlay.has_name()) base->set_name(overlay.name());
  if (overlay.has_executor()) base->mutable_executor()->MergeFrom(overlay.executor());
  if (overlay.has_profiler()) base->mutable_profiler()->MergeFrom(overlay.profiler());
  for (const auto& plugin : overlay.plugin()) {
    bool present = false;
    for (const auto& p : base->plugin()) present |= p.path() == plugin.path();
    if (!present) *base->add_plugin() = plugin;
  }
  for (const NodeConfig& over : overlay.node()) {
    if (over.name().empty()) return InvalidArgumentError("overlay node without a name");
    int index = -1;
    for (int i = 0; i < base->node_size(); ++i) {
      if (base->node(i).name() == over.name()) index = i;
    }
    if (index < 0) {
      if (over.remove()) {
        return NotFoundError(StrCat() << "overlay removes node '" << over.name()
                                      << "', which the base graph does not have");
      }
      *base->add_node() = over;
      continue;
    }
    auto* nodes = base->mutable_node();
    if (over.remove()) {
      nodes->erase(nodes->begin() + index);
      continue;
    }
    NodeConfig* target = base->mutable_node(index);
    if (over.has_type() && over.type() != target->type()) {
      target->set_type(over.type());
      target->clear_options();
    }
    if (over.input_stream_size() > 0) *target->mutable_input_stream() = over.input_stream();
    if (over.output_stream_size() > 0) *target->mutable_output_stream() = over.output_stream();
    if (over.has_max_concurrency()) target->set_max_concurrency(over.max_concurrency());
    if (over.has_options()) {
      if (!target->has_options() || target->options().type_url() != over.options().type_url()) {
        *target->mutable_options() = over.options();
      } else {
        TBP_ASSIGN_OR_RETURN(auto merged, UnpackNodeOptions(*target));
        TBP_ASSIGN_OR_RETURN(auto extra, UnpackNodeOptions(over));
        MergeReplacingRepeated(*extra, merged.get());
        target->mutable_options()->PackFrom(*merged);
      }
    }
  }
  return OkStatus();
}

Status ApplySet(GraphConfig* config, const std::string& assignment) {
  const std::string context = "--set '" + assignment + "'";
  const size_t eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    return InvalidArgumentError(context + ": expected target.field=value");
  }
  const std::vector<std::string> path = Split(assignment.substr(0, eq), '.');
  const std::string value = assignment.substr(eq + 1);
  if (path.size() < 2) return InvalidArgumentError(context + ": expected target.field=value");
  const std::vector<std::string> field_path(path.begin() + 1, path.end());
  if (path[0] == "executor") return SetField(config->mutable_executor(), field_path, value, context);
  if (path[0] == "profiler") return SetField(config->mutable_profiler(), field_path, value, context);

  for (NodeConfig& node : *config->mutable_node()) {
    if (node.name() != path[0]) continue;
    if (field_path.size() == 1 && field_path[0] == "max_concurrency") {
      return SetField(&node, field_path, value, context);
    }
    TBP_ASSIGN_OR_RETURN(auto options, UnpackNodeOptions(node));
    if (!options) {
      return InvalidArgumentError(StrCat() << context << ": node '" << node.name() << "' (" << node.type()
                                           << ") takes no options");
    }
    TBP_RETURN_IF_ERROR(SetField(options.get(), field_path, value, context + ": node '" + node.name() + "'"));
    node.mutable_options()->PackFrom(*options);
    return OkStatus();
  }
  std::string names;
  for (const auto& n : config->node()) names += (names.empty() ? "" : ", ") + n.name();
  return NotFoundError(StrCat() << context << ": no node named '" << path[0] << "' (nodes: " << names
                                << "; or executor, profiler)");
}

std::vector<std::string> DefaultPluginDirs() {
  std::vector<std::string> dirs;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    dirs.push_back(exe.parent_path().string());
    dirs.push_back((exe.parent_path().parent_path() / "lib").string());
  }
  return dirs;
}

StatusOr<GraphConfig> ResolveGraph(const GraphSources& sources) {
  std::vector<std::string> files = {sources.graph_path};
  files.insert(files.end(), sources.overlay_paths.begin(), sources.overlay_paths.end());

  // 1. Load every plugin named by any of the files, so their option types are known.
  std::vector<std::string> resolved_plugins;
  for (const auto& file : files) {
    TBP_ASSIGN_OR_RETURN(const std::string text, ReadFile(file));
    TBP_ASSIGN_OR_RETURN(const auto paths, ScanPluginPaths(text, file));
    std::vector<std::string> dirs = {fs::absolute(file).parent_path().string()};
    dirs.insert(dirs.end(), sources.plugin_dirs.begin(), sources.plugin_dirs.end());
    for (const auto& path : paths) {
      auto loaded = LoadPlugin(path, dirs);
      if (!loaded.ok()) return loaded.status().WithPrefix(file);
      resolved_plugins.push_back(loaded->path);
    }
  }
  // 2. Parse and merge.
  TBP_ASSIGN_OR_RETURN(GraphConfig config, LoadGraphFile(sources.graph_path));
  for (const auto& overlay_path : sources.overlay_paths) {
    TBP_ASSIGN_OR_RETURN(const GraphConfig overlay, LoadGraphFile(overlay_path));
    TBP_RETURN_IF_ERROR(MergeOverlay(&config, overlay).WithPrefix(overlay_path));
  }
  for (const auto& set : sources.sets) TBP_RETURN_IF_ERROR(ApplySet(&config, set));
  if (!sources.device.empty()) config.mutable_executor()->set_device(sources.device);
  if (!sources.precision.empty()) {
    std::string name = sources.precision;
    std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::toupper(c); });
    Precision precision;
    if (!Precision_Parse(name, &precision)) {
      return InvalidArgumentError("--precision '" + sources.precision + "': expected FP32 or BF16");
    }
    config.mutable_executor()->set_precision(precision);
  }
  // 3. Record resolved plugin paths so the written config reproduces the run.
  config.clear_plugin();
  for (const auto& p : resolved_plugins) {
    bool present = false;
    for (const auto& q : config.plugin()) present |= q.path() == p;
    if (!present) config.add_plugin()->set_path(p);
  }
  return config;
}

}  // namespace tbp
