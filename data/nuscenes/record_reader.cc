#include "data/nuscenes/record_reader.h"

#include <limits>

#include "core/status.h"

namespace tbp::nuscenes {

using json = nlohmann::json;

namespace {

// Sample tokens name output folders (`tbp labels`, tensor dumps, pictures: <out>/<token>/), and
// every token can end up in one through a foreign key, so each must be a safe file name:
// nuScenes' own are 32 hex digits. Unicode is fine (the parser has already checked UTF-8).
// 128 bytes leaves room for suffixes such as ".png" within NAME_MAX (255 on ext4, XFS, tmpfs).
constexpr size_t kMaxTokenBytes = 128;

std::string UnsafeTokenReason(const std::string& s) {
  if (s.size() > kMaxTokenBytes) {
    return StrCat() << "token of " << s.size() << " bytes ('" << s.substr(0, 16)
                    << "...'): tokens name output folders, "
                    << "so at most " << kMaxTokenBytes << " bytes";
  }
  if (s == "." || s == "..") return StrCat() << "token '" << s << "' cannot name a folder";
  for (const char c : s) {
    if (c == '/' || c == '\\') return StrCat() << "token '" << s << "' cannot name a folder: it contains '" << c << "'";
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      return StrCat() << "token cannot name a folder: it contains control character "
                      << static_cast<int>(static_cast<unsigned char>(c));
    }
  }
  return "";
}

}  // namespace

RecordReader::RecordReader(const json& record, const char* table, size_t index, StringPool* pool, StringArena* text,
                           std::vector<Problem>* problems)
    : record_(record), table_(table), name_(StrCat() << "#" << index), pool_(pool), text_(text), problems_(problems) {
  if (!record_.is_object()) {
    Report("", StrCat() << "expected a JSON object, got " << record_.type_name());
  }
}

void RecordReader::Report(const char* field, std::string message) {
  problems_->push_back({table_, name_, field, std::move(message)});
}

bool RecordReader::Has(const char* field) const { return record_.is_object() && record_.contains(field); }

const json* RecordReader::Get(const char* field) {
  if (!record_.is_object()) return nullptr;  // already reported once
  auto it = record_.find(field);
  if (it == record_.end()) {
    Report(field, "missing field");
    return nullptr;
  }
  return &*it;
}

TokenId RecordReader::Token() {
  const json* v = Get("token");
  if (v == nullptr) return kEmptyToken;
  if (!v->is_string()) {
    Report("token", StrCat() << "expected a string, got " << v->type_name());
    return kEmptyToken;
  }
  const auto& s = v->get_ref<const std::string&>();
  if (s.empty()) {
    Report("token", "empty token");
    return kEmptyToken;
  }
  if (const std::string reason = UnsafeTokenReason(s); !reason.empty()) {
    Report("token", reason);  // still interned below, so its references do not dangle as well
  } else {
    name_ = s;
  }
  return pool_->Intern(s);
}

TokenId RecordReader::Ref(const char* field) {
  const json* v = Get(field);
  if (v == nullptr) return kEmptyToken;
  if (!v->is_string()) {
    Report(field, StrCat() << "expected a token string, got " << v->type_name());
    return kEmptyToken;
  }
  return pool_->Intern(v->get_ref<const std::string&>());
}

std::vector<TokenId> RecordReader::RefList(const char* field, bool* present) {
  std::vector<TokenId> out;
  if (present != nullptr) *present = Has(field);
  const json* v = Get(field);
  if (v == nullptr) return out;
  if (!v->is_array()) {
    Report(field, StrCat() << "expected a list of tokens, got " << v->type_name());
    return out;
  }
  out.reserve(v->size());
  for (size_t i = 0; i < v->size(); ++i) {
    const json& e = (*v)[i];
    if (!e.is_string()) {
      Report(field, StrCat() << "element " << i << ": expected a token string, got " << e.type_name());
      continue;
    }
    out.push_back(pool_->Intern(e.get_ref<const std::string&>()));
  }
  return out;
}

std::string_view RecordReader::Text(const char* field, bool interned) {
  const json* v = Get(field);
  if (v == nullptr) return {};
  if (!v->is_string()) {
    Report(field, StrCat() << "expected a string, got " << v->type_name());
    return {};
  }
  const auto& s = v->get_ref<const std::string&>();
  return interned ? pool_->Str(pool_->Intern(s)) : text_->Add(s);
}

int64_t RecordReader::Int(const char* field) {
  const json* v = Get(field);
  if (v == nullptr) return 0;
  if (!v->is_number_integer()) {
    Report(field, StrCat() << "expected an integer, got " << v->type_name());
    return 0;
  }
  return v->is_number_unsigned() ? static_cast<int64_t>(v->get<uint64_t>()) : v->get<int64_t>();
}

bool RecordReader::Bool(const char* field) {
  const json* v = Get(field);
  if (v == nullptr) return false;
  if (!v->is_boolean()) {
    Report(field, StrCat() << "expected true or false, got " << v->type_name());
    return false;
  }
  return v->get<bool>();
}

void RecordReader::ReadNumbers(const char* field, double* out, size_t n) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (size_t i = 0; i < n; ++i) out[i] = nan;
  const json* v = Get(field);
  if (v == nullptr) return;
  if (!v->is_array() || v->size() != n) {
    const std::string got =
        v->is_array() ? std::string(StrCat() << v->size() << " elements") : std::string(v->type_name());
    Report(field, StrCat() << "expected a list of " << n << " numbers, got " << got);
    return;
  }
  for (size_t i = 0; i < n; ++i) {
    const json& e = (*v)[i];
    if (e.is_number()) {
      out[i] = e.get<double>();
    } else if (!e.is_null()) {
      Report(field, StrCat() << "element " << i << ": expected a number, got " << e.type_name());
    }
  }
}

bool RecordReader::Intrinsic(const char* field, std::array<double, 9>* out) {
  out->fill(0.0);
  const json* v = Get(field);
  if (v == nullptr) return false;
  if (v->is_array() && v->empty()) return false;
  bool ok = v->is_array() && v->size() == 3;
  for (size_t r = 0; ok && r < 3; ++r) {
    const json& row = (*v)[r];
    ok = row.is_array() && row.size() == 3;
    for (size_t c = 0; ok && c < 3; ++c) {
      ok = row[c].is_number();
      if (ok) (*out)[r * 3 + c] = row[c].get<double>();
    }
  }
  if (!ok) {
    Report(field, "expected a 3x3 list of numbers or [] (non-camera)");
    return false;
  }
  return true;
}

}  // namespace tbp::nuscenes
