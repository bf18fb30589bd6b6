#include "model/backbone/state_dict_io.h"

#include <torch/serialize.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>

namespace tbp::model {
namespace {

bool StartsWith(const std::string& s, const std::string& p) {
  return s.size() >= p.size() && s.compare(0, p.size(), p) == 0;
}

std::string Join(const std::vector<std::string>& v) {
  std::string out;
  for (size_t i = 0; i < v.size(); ++i) out += (i ? ", " : "") + v[i];
  return out;
}

std::string ShapeString(const torch::Tensor& t) {
  std::ostringstream os;
  os << t.sizes();
  return os.str();
}

}  // namespace

StatusOr<NamedTensors> ParseStateDict(const std::vector<char>& bytes, const std::string& what) {
  // A zip archive starts with "PK\x03\x04"; the legacy torch.save format is a bare pickle.
  if (bytes.size() < 4 || bytes[0] != 'P' || bytes[1] != 'K') {
    return InvalidArgumentError(StrCat() << what << ": not a zip-format torch.save file (save it from Python with "
                                         << "torch.save(dict(model.state_dict()), path), without "
                                         << "_use_new_zipfile_serialization=False)");
  }
  c10::IValue root;
  try {
    root = torch::pickle_load(bytes);
  } catch (const std::exception& e) {
    // The usual cause: the state_dict was saved as returned by Module.state_dict(), an
    // OrderedDict, whose pickle LibTorch 1.13 cannot rebuild (a plain dict works).
    std::string first_line = e.what();
    first_line = first_line.substr(0, first_line.find('\n'));
    return InvalidArgumentError(
        StrCat() << what << ": torch::pickle_load failed (" << first_line
                 << "). Save a plain dict from Python: torch.save(dict(model.state_dict()), path)");
  }
  for (int depth = 0; depth < 2 && root.isGenericDict(); ++depth) {
    auto dict = root.toGenericDict();
    bool unwrapped = false;
    for (const char* key : {"state_dict", "model"}) {
      if (dict.contains(key) && dict.at(key).isGenericDict()) {
        root = dict.at(key);
        unwrapped = true;
        break;
      }
    }
    if (!unwrapped) break;
  }
  if (!root.isGenericDict()) {
    return InvalidArgumentError(StrCat() << what << ": top-level object is " << root.tagKind()
                                         << ", not a dict of tensors");
  }
  NamedTensors out;
  for (const auto& entry : root.toGenericDict()) {
    if (!entry.key().isString()) {
      return InvalidArgumentError(StrCat() << what << ": a key is " << entry.key().tagKind() << ", not a string");
    }
    const std::string name = entry.key().toStringRef();
    if (!entry.value().isTensor()) {
      return InvalidArgumentError(StrCat() << what << ": entry '" << name << "' is " << entry.value().tagKind()
                                           << ", not a tensor");
    }
    out.emplace_back(name, entry.value().toTensor());
  }
  return out;
}

StatusOr<NamedTensors> ReadStateDictFile(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    return InvalidArgumentError(StrCat() << "'" << path << "' is a directory, not a state_dict file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError(StrCat() << "cannot open state_dict file '" << path << "'");
  std::vector<char> bytes;
  try {
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  } catch (const std::exception& e) {  // libstdc++'s filebuf throws on read errors
    return DataLossError(StrCat() << "error reading '" << path << "': " << e.what());
  }
  if (in.bad()) return DataLossError(StrCat() << "error reading '" << path << "'");
  return ParseStateDict(bytes, "'" + path + "'");
}

Status WriteStateDictFile(const std::string& path, const NamedTensors& tensors) {
  c10::impl::GenericDict dict(c10::StringType::get(), c10::TensorType::get());
  for (const auto& [name, t] : tensors) dict.insert(name, t.detach().cpu().contiguous());
  std::vector<char> bytes;
  try {
    bytes = torch::pickle_save(c10::IValue(dict));
  } catch (const std::exception& e) {
    return InternalError(StrCat() << "torch::pickle_save failed for '" << path << "': " << e.what());
  }
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return NotFoundError(StrCat() << "cannot write '" << tmp << "'");
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) return DataLossError(StrCat() << "short write to '" << tmp << "'");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    return InternalError(StrCat() << "cannot rename '" << tmp << "' to '" << path << "'");
  }
  return OkStatus();
}

NamedTensors ModuleStateDict(const torch::nn::Module& module) {
  NamedTensors out;
  for (const auto& p : module.named_parameters(/*recurse=*/true)) out.emplace_back(p.key(), p.value());
  for (const auto& b : module.named_buffers(/*recurse=*/true)) out.emplace_back(b.key(), b.value());
  return out;
}

Status LoadStateDict(torch::nn::Module& module, const NamedTensors& tensors, const LoadStateDictOptions& options) {
  std::map<std::string, torch::Tensor> file;
  std::vector<std::string> unexpected, duplicate;
  for (const auto& [raw, t] : tensors) {
    if (!StartsWith(raw, options.prefix)) continue;
    const std::string name = raw.substr(options.prefix.size());
    if (!file.emplace(name, t).second) duplicate.push_back(name);
  }
  const NamedTensors targets = ModuleStateDict(module);
  std::vector<std::string> missing, mismatched;
  std::map<std::string, bool> used;
  for (const auto& [name, dst] : targets) {
    auto it = file.find(name);
    if (it == file.end()) {
      missing.push_back(name);
      continue;
    }
    used[name] = true;
    const torch::Tensor& src = it->second;
    if (!src.sizes().equals(dst.sizes())) {
      mismatched.push_back(name + " (file " + ShapeString(src) + " vs module " + ShapeString(dst) + ")");
    } else if (src.scalar_type() != dst.scalar_type()) {
      mismatched.push_back(name + " (file dtype " + std::string(c10::toString(src.scalar_type())) + " vs module " +
                           std::string(c10::toString(dst.scalar_type())) + ")");
    }
  }
  for (const auto& [name, t] : file) {
    if (used.count(name)) continue;
    bool ignored = false;
    for (const auto& p : options.ignore_prefixes) ignored = ignored || StartsWith(name, p);
    if (!ignored) unexpected.push_back(name);
  }
  if (!missing.empty() || !unexpected.empty() || !mismatched.empty() || !duplicate.empty()) {
    std::string msg = "state_dict does not match the module:";
    if (!missing.empty()) msg += " missing: " + Join(missing) + ";";
    if (!unexpected.empty()) msg += " unexpected: " + Join(unexpected) + ";";
    if (!mismatched.empty()) msg += " shape mismatch: " + Join(mismatched) + ";";
    if (!duplicate.empty()) msg += " duplicate: " + Join(duplicate) + ";";
    msg.pop_back();
    return InvalidArgumentError(msg);
  }
  torch::NoGradGuard no_grad;
  for (const auto& [name, dst] : targets) {
    torch::Tensor d = dst;  // shares storage with the module's tensor
    d.copy_(file.at(name));
  }
  return OkStatus();
}

Status LoadTorchvisionResNet(torch::nn::Module& resnet, const std::string& path) {
  auto sd = ReadStateDictFile(path);
  if (!sd.ok()) return sd.status();
  LoadStateDictOptions options;
  options.ignore_prefixes = {"fc."};
  return LoadStateDict(resnet, *sd, options).WithPrefix("loading '" + path + "'");
}

}  // namespace tbp::model
