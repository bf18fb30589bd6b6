#include "data/nuscenes/splits.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <set>
#include <sstream>

#include "data/nuscenes/json_reader.h"

namespace tbp::nuscenes {
namespace {

// The devkit's python-sdk/nuscenes/utils/splits.py as inclusive scene-number ranges,
// copied from docs/data.md's appendix (train = train_detect ∪ train_track).
constexpr const char* kTrain =
    "0001-0002 0004-0011 0019-0034 0041-0076 0120-0135 0138-0139 0149-0152 0154-0155 0157-0168 "
    "0170-0185 0187-0188 0190-0196 0199-0200 0202-0204 0206-0214 0218-0220 0222 0224-0264 "
    "0283-0306 0315-0318 0321 0323-0324 0328 0347-0386 0388-0403 0405-0408 0410-0459 0461-0465 "
    "0467-0469 0471-0472 0474-0480 0499-0502 0504-0515 0517-0518 0525-0539 0541-0546 0566 0568 "
    "0570-0578 0580 0582-0600 0639-0679 0681 0683-0689 0695-0698 0700-0701 0703-0719 0726-0728 "
    "0730-0731 0733-0741 0744 0746-0747 0749-0752 0757-0765 0767-0769 0786-0787 0789-0792 "
    "0803-0806 0808-0813 0815-0817 0819-0822 0847-0856 0858 0860-0866 0868-0873 0875-0878 0880 "
    "0882-0903 0945 0947 0949 0952-0953 0955-0961 0975-0984 0988-0992 0994-1025 1044-1058 "
    "1074-1102 1104-1110";
constexpr const char* kVal =
    "0003 0012-0018 0035-0036 0038-0039 0092-0110 0221 0268-0278 0329-0332 0344-0346 0519-0524 "
    "0552-0565 0625-0627 0629-0630 0632-0638 0770-0771 0775 0777-0778 0780-0784 0794-0800 0802 "
    "0904-0917 0919-0931 0962-0963 0966-0969 0971-0972 1059-1073";
constexpr const char* kTest =
    "0077-0091 0111-0119 0140 0142-0148 0265-0266 0279-0282 0307-0314 0333-0343 0481-0498 "
    "0547-0551 0601-0604 0606-0624 0827-0831 0833-0842 0844-0846 0932-0933 0935-0943 1026-1043";
constexpr const char* kMiniTrain = "0061 0553 0655 0757 0796 1077 1094 1100";
constexpr const char* kMiniVal = "0103 0916";

std::string SceneName(int number) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "scene-%04d", number);
  return buf;
}

std::vector<std::string> ExpandRanges(const char* ranges) {
  std::vector<std::string> names;
  std::istringstream in(ranges);
  std::string item;
  while (in >> item) {
    const size_t dash = item.find('-');
    const int first = std::stoi(item.substr(0, dash));
    const int last = dash == std::string::npos ? first : std::stoi(item.substr(dash + 1));
    for (int n = first; n <= last; ++n) names.push_back(SceneName(n));
  }
  return names;
}

std::string JoinNames(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

}  // namespace

const std::vector<std::string>& StandardSplitNames() {
  static const std::vector<std::string> kNames = {"mini_train", "mini_val", "test", "train", "val"};
  return kNames;
}

std::vector<std::string> StandardSplitScenes(std::string_view split) {
  if (split == "train") return ExpandRanges(kTrain);
  if (split == "val") return ExpandRanges(kVal);
  if (split == "test") return ExpandRanges(kTest);
  if (split == "mini_train") return ExpandRanges(kMiniTrain);
  if (split == "mini_val") return ExpandRanges(kMiniVal);
  return {};
}

StatusOr<Splits> Splits::Load(const std::string& dataroot, const std::string& version) {
  Splits splits;
  const std::string path = (std::filesystem::path(dataroot) / version / "splits.json").string();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return splits;
  TBP_ASSIGN_OR_RETURN(nlohmann::json doc, ReadJsonDocument(path));
  if (!doc.is_object()) {
    return InvalidArgumentError(StrCat() << path << ": expected an object {split: [scene names]}, got "
                                         << doc.type_name());
  }
  for (const auto& [name, scenes] : doc.items()) {
    bool ok = scenes.is_array();
    std::vector<std::string> names;
    for (size_t i = 0; ok && i < scenes.size(); ++i) {
      ok = scenes[i].is_string();
      if (ok) names.push_back(scenes[i].get<std::string>());
    }
    if (!ok) {
      return InvalidArgumentError(StrCat() << path << ": split '" << name << "': expected a list of scene names");
    }
    splits.custom_[name] = std::move(names);
  }
  return splits;
}

std::vector<std::string> Splits::Names() const {
  std::set<std::string> names(StandardSplitNames().begin(), StandardSplitNames().end());
  for (const auto& [name, scenes] : custom_) names.insert(name);
  return {names.begin(), names.end()};
}

StatusOr<std::vector<std::string>> Splits::Scenes(std::string_view split) const {
  auto it = custom_.find(std::string(split));
  if (it != custom_.end()) return it->second;
  std::vector<std::string> scenes = StandardSplitScenes(split);
  if (scenes.empty()) {
    return NotFoundError(StrCat() << "unknown split '" << split << "'; known splits: " << JoinNames(Names()));
  }
  return scenes;
}

StatusOr<std::vector<Row>> SplitSceneRows(const Database& db, const Splits& splits, std::string_view split) {
  TBP_ASSIGN_OR_RETURN(std::vector<std::string> names, splits.Scenes(split));
  std::vector<Row> rows;
  std::vector<std::string> missing;
  for (const auto& name : names) {
    const Row r = db.FindSceneByName(name);
    if (r == kNoRow) {
      missing.push_back(name);
    } else {
      rows.push_back(r);
    }
  }
  if (!missing.empty()) {
    const size_t shown = std::min<size_t>(missing.size(), 10);
    return NotFoundError(StrCat() << "split '" << split << "': " << missing.size() << " of " << names.size()
                                  << " scenes are not in " << db.version() << ": "
                                  << JoinNames({missing.begin(), missing.begin() + shown})
                                  << (missing.size() > shown ? ", ..." : ""));
  }
  return rows;
}

}  // namespace tbp::nuscenes
