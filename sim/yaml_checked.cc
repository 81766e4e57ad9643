#include "sim/yaml_checked.h"

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/exceptions.h>
#include <yaml-cpp/mark.h>
#include <yaml-cpp/parser.h>

#include <charconv>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <system_error>

#include "sim/scenario.h"

namespace shapeprobe::sim {

namespace internal {

YamlNode* YamlNode::Find(std::string_view key) {
  for (auto& [k, v] : entries)
    if (k.scalar == key) return &v;
  return nullptr;
}

const YamlNode* YamlNode::Find(std::string_view key) const {
  for (const auto& [k, v] : entries)
    if (k.scalar == key) return &v;
  return nullptr;
}

int64_t YamlNode::Count() const {
  int64_t n = 1;
  for (const auto& item : items) n += item.Count();
  for (const auto& [k, v] : entries) n += k.Count() + v.Count();
  return n;
}

std::string YamlNode::Describe() const {
  switch (kind) {
    case Kind::kNull:
      return "no value (null)";
    case Kind::kScalar:
      return (quoted ? "the quoted string \"" : "\"") + scalar + "\"";
    case Kind::kSequence:
      return "a sequence of " + std::to_string(items.size()) + " item" + (items.size() == 1 ? "" : "s");
    case Kind::kMap:
      return "a map";
  }
  return "?";
}

std::string JoinPath(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}

std::string IndexPath(const std::string& parent, size_t index) {
  return parent + "[" + std::to_string(index) + "]";
}

namespace {

std::string Where(const std::string& file, const YAML::Mark& mark) {
  if (mark.is_null() || mark.line < 0) return file;
  return file + ":" + std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1);
}

// Builds the YamlNode tree from parser events, expanding aliases by copy under the node budget.
class TreeBuilder : public YAML::EventHandler {
 public:
  TreeBuilder(std::string file, std::string fixed_where, const std::string* text = nullptr)
      : file_(std::move(file)), fixed_where_(std::move(fixed_where)), text_(text) {}

  void OnDocumentStart(const YAML::Mark& mark) override { ++documents_; document_mark_ = mark; }
  void OnDocumentEnd() override {}

  void OnNull(const YAML::Mark& mark, YAML::anchor_t anchor) override {
    YamlNode node = Make(YamlNode::Kind::kNull, mark);
    Complete(std::move(node), anchor, mark);
  }

  void OnAlias(const YAML::Mark& mark, YAML::anchor_t anchor) override {
    auto it = anchors_.find(anchor);
    if (it == anchors_.end())
      throw ScenarioError(At(mark), "", "an alias refers to a node that contains it (recursive alias)");
    const int64_t size = it->second.second;
    if (total_ + size > kMaxYamlNodes)
      throw ScenarioError(At(mark), "",
                          "this alias expands the document beyond " + std::to_string(kMaxYamlNodes) +
                              " nodes (a YAML alias bomb?)",
                          "aliases while the expanded document stays below " + std::to_string(kMaxYamlNodes) +
                              " nodes");
    total_ += size;
    YamlNode copy = it->second.first;
    Complete(std::move(copy), YAML::NullAnchor, mark);
  }

  void OnScalar(const YAML::Mark& mark, const std::string& tag, YAML::anchor_t anchor,
                const std::string& value) override {
    CheckTag(mark, tag);
    YamlNode node = Make(YamlNode::Kind::kScalar, mark);
    node.scalar = value;
    node.quoted = tag == "!";
    if (node.quoted) CheckClosed(mark);
    Complete(std::move(node), anchor, mark);
  }

  // yaml-cpp takes a quoted scalar that the text ends inside, followed by a newline, for a whole one (the rest of
  // the file becomes its value): the closing quote is looked for in the text.
  void CheckClosed(const YAML::Mark& mark) const {
    if (text_ == nullptr || mark.pos < 0 || static_cast<size_t>(mark.pos) >= text_->size()) return;
    const std::string& t = *text_;
    const char quote = t[static_cast<size_t>(mark.pos)];
    if (quote != '"' && quote != '\'') return;
    for (size_t i = static_cast<size_t>(mark.pos) + 1; i < t.size(); ++i) {
      if (quote == '"' && t[i] == '\\') {
        ++i;
      } else if (t[i] == quote) {
        if (quote == '\'' && i + 1 < t.size() && t[i + 1] == '\'') {
          ++i;  // '' inside single quotes
          continue;
        }
        return;
      }
    }
    throw ScenarioError(At(mark), "",
                        std::string("YAML syntax error: a ") + (quote == '"' ? "double" : "single") +
                            "-quoted string that is never closed (the text ends inside it: truncated?)");
  }

  void OnSequenceStart(const YAML::Mark& mark, const std::string& tag, YAML::anchor_t anchor,
                       YAML::EmitterStyle::value) override {
    CheckTag(mark, tag);
    Open(Make(YamlNode::Kind::kSequence, mark), anchor, mark);
  }
  void OnSequenceEnd() override { Close(); }

  void OnMapStart(const YAML::Mark& mark, const std::string& tag, YAML::anchor_t anchor,
                  YAML::EmitterStyle::value) override {
    CheckTag(mark, tag);
    Open(Make(YamlNode::Kind::kMap, mark), anchor, mark);
  }
  void OnMapEnd() override { Close(); }

  int documents() const { return documents_; }
  const YAML::Mark& document_mark() const { return document_mark_; }
  bool has_root() const { return has_root_; }
  YamlNode TakeRoot() { return std::move(root_); }
  std::string At(const YAML::Mark& mark) const { return fixed_where_.empty() ? Where(file_, mark) : fixed_where_; }

 private:
  struct Frame {
    YamlNode node;
    YAML::anchor_t anchor = YAML::NullAnchor;
    YAML::Mark mark;
    bool have_key = false;
    YamlNode key;
  };

  YamlNode Make(YamlNode::Kind kind, const YAML::Mark& mark) {
    if (++total_ > kMaxYamlNodes)
      throw ScenarioError(At(mark), "", "the document has more than " + std::to_string(kMaxYamlNodes) + " nodes");
    YamlNode node;
    node.kind = kind;
    node.where = At(mark);
    return node;
  }

  void CheckTag(const YAML::Mark& mark, const std::string& tag) {
    if (!tag.empty() && tag != "?" && tag != "!")
      throw ScenarioError(At(mark), "", "YAML tags are not supported (found '" + tag + "')");
  }

  void Open(YamlNode node, YAML::anchor_t anchor, const YAML::Mark& mark) {
    if (static_cast<int>(stack_.size()) >= kMaxYamlDepth)
      throw ScenarioError(At(mark), "", "nesting deeper than " + std::to_string(kMaxYamlDepth) + " levels");
    stack_.push_back(Frame{std::move(node), anchor, mark, false, {}});
  }

  void Close() {
    Frame frame = std::move(stack_.back());
    stack_.pop_back();
    Complete(std::move(frame.node), frame.anchor, frame.mark);
  }

  void Complete(YamlNode node, YAML::anchor_t anchor, const YAML::Mark& mark) {
    if (anchor != YAML::NullAnchor) {
      const int64_t count = node.Count();
      anchors_[anchor] = {node, count};
    }
    if (stack_.empty()) {
      root_ = std::move(node);
      has_root_ = true;
      return;
    }
    Frame& top = stack_.back();
    if (top.node.kind == YamlNode::Kind::kSequence) {
      top.node.items.push_back(std::move(node));
      return;
    }
    if (!top.have_key) {
      if (node.kind != YamlNode::Kind::kScalar)
        throw ScenarioError(node.where, "", "map keys must be plain scalars, found " + node.Describe());
      for (const auto& [k, v] : top.node.entries)
        if (k.scalar == node.scalar)
          throw ScenarioError(node.where, node.scalar, "duplicate key (first at " + k.where + ")");
      top.key = std::move(node);
      top.have_key = true;
      return;
    }
    top.node.entries.emplace_back(std::move(top.key), std::move(node));
    top.have_key = false;
  }

  std::string file_;
  std::string fixed_where_;
  const std::string* text_ = nullptr;  // the parsed text (CheckClosed)
  std::vector<Frame> stack_;
  std::map<YAML::anchor_t, std::pair<YamlNode, int64_t>> anchors_;
  int64_t total_ = 0;
  int documents_ = 0;
  YAML::Mark document_mark_;
  YamlNode root_;
  bool has_root_ = false;
};

}  // namespace

YamlNode ParseYaml(const std::string& text, const std::string& file, const std::string& fixed_where) {
  std::istringstream in(text);
  TreeBuilder builder(file, fixed_where, &text);
  try {
    YAML::Parser parser(in);
    if (!parser.HandleNextDocument(builder)) {
      YamlNode empty;
      empty.where = fixed_where.empty() ? file + ":1:1" : fixed_where;
      return empty;
    }
    TreeBuilder second(file, fixed_where);
    if (parser.HandleNextDocument(second))
      throw ScenarioError(second.At(second.document_mark()), "",
                          "a second YAML document ('---'); a scenario is a single document");
  } catch (const YAML::ParserException& e) {
    const bool unclosed = e.msg.rfind("end of ", 0) == 0 && e.msg.find(" not found") != std::string::npos;
    throw ScenarioError(builder.At(e.mark), "",
                        "YAML syntax error: " + e.msg + (unclosed ? " (the text ends before it is closed: truncated?)" : ""));
  }
  return builder.TakeRoot();
}

std::string ReadTextFile(const std::string& path) {
  std::error_code dir_ec;
  if (std::filesystem::is_directory(path, dir_ec)) throw ScenarioError(path, "", "is a folder, not a YAML file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ScenarioError(path, "", "cannot open the file (" + std::error_code(errno, std::generic_category()).message() + ")");
  std::string text;
  char buffer[1 << 16];
  while (in.read(buffer, sizeof buffer) || in.gcount() > 0) {
    text.append(buffer, static_cast<size_t>(in.gcount()));
    if (static_cast<int64_t>(text.size()) > kMaxYamlBytes)
      throw ScenarioError(path, "", "the file is larger than " + std::to_string(kMaxYamlBytes) + " bytes",
                          "scenario files up to " + std::to_string(kMaxYamlBytes >> 20) + " MiB");
  }
  if (in.bad()) throw ScenarioError(path, "", "read error");
  size_t start = 0;
  if (text.compare(0, 3, "\xEF\xBB\xBF") == 0) start = 3;  // UTF-8 byte order mark
  int line = 1, col = 1;
  for (size_t i = start; i < text.size();) {
    const auto c = static_cast<unsigned char>(text[i]);
    auto fail = [&](const std::string& what) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "0x%02X", c);
      throw ScenarioError(path + ":" + std::to_string(line) + ":" + std::to_string(col), "",
                          "not a text file: " + what + " (byte " + hex + " at offset " + std::to_string(i) + ")",
                          "UTF-8 YAML text without control characters other than tab and newline");
    };
    if (c == '\n') {
      ++line;
      col = 1;
      ++i;
      continue;
    }
    if (c < 0x80) {
      if ((c < 0x20 && c != '\t' && c != '\r') || c == 0x7F) fail(c == 0 ? "NUL byte" : "control character");
      ++col;
      ++i;
      continue;
    }
    int extra = 0;
    uint32_t cp = 0;
    if ((c & 0xE0) == 0xC0) { extra = 1; cp = c & 0x1F; }
    else if ((c & 0xF0) == 0xE0) { extra = 2; cp = c & 0x0F; }
    else if ((c & 0xF8) == 0xF0) { extra = 3; cp = c & 0x07; }
    else fail("invalid UTF-8");
    if (i + extra >= text.size()) fail("truncated UTF-8 sequence");
    for (int k = 1; k <= extra; ++k) {
      const auto cc = static_cast<unsigned char>(text[i + k]);
      if ((cc & 0xC0) != 0x80) fail("invalid UTF-8");
      cp = (cp << 6) | (cc & 0x3F);
    }
    static constexpr uint32_t kMin[] = {0, 0x80, 0x800, 0x10000};
    if (cp < kMin[extra] || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) fail("invalid UTF-8");
    i += extra + 1;
    ++col;
  }
  return text.substr(start);
}

MapReader::MapReader(const YamlNode& node, std::string path, std::vector<std::string> allowed)
    : node_(node), path_(std::move(path)), allowed_(std::move(allowed)) {
  std::string list;
  for (const auto& a : allowed_) list += (list.empty() ? "" : ", ") + a;
  if (node.kind != YamlNode::Kind::kMap && node.kind != YamlNode::Kind::kNull)
    Fail(node, path_, "expected a map, got " + node.Describe(), "a map with keys " + list);
  for (const auto& [k, v] : node.entries) {
    bool ok = false;
    for (const auto& a : allowed_) ok = ok || a == k.scalar;
    if (!ok) throw ScenarioError(k.where, JoinPath(path_, k.scalar), "unknown key", list);
  }
}

const YamlNode* MapReader::Find(const std::string& key) const { return node_.Find(key); }

const YamlNode* MapReader::FindKey(const std::string& key) const {
  for (const auto& [k, v] : node_.entries)
    if (k.scalar == key) return &k;
  return nullptr;
}

const YamlNode& MapReader::Require(const std::string& key, const std::string& allowed) const {
  const YamlNode* value = Find(key);
  if (value == nullptr) throw ScenarioError(node_.where, Child(key), "missing required key", allowed);
  return *value;
}

void Fail(const YamlNode& node, const std::string& path, const std::string& problem, const std::string& allowed) {
  throw ScenarioError(node.where, path, problem, allowed);
}

namespace {
bool ParseDouble(const std::string& s, double* value) {
  const char* begin = s.data();
  const char* end = s.data() + s.size();
  if (begin != end && *begin == '+') ++begin;
  if (begin == end || *begin == '+' || (*begin == '-' && begin != s.data())) return false;
  // from_chars accepts "inf"/"nan"; YAML spells those ".inf"/".nan". Both are rejected by the caller.
  auto [ptr, ec] = std::from_chars(begin, end, *value, std::chars_format::general);
  return ec == std::errc() && ptr == end;
}

const YamlNode& RequireScalar(const YamlNode& node, const std::string& path, const std::string& what,
                              const std::string& allowed) {
  if (node.kind != YamlNode::Kind::kScalar || node.quoted)
    Fail(node, path, "expected " + what + ", got " + node.Describe(), allowed);
  return node;
}
}  // namespace

double ReadNumber(const YamlNode& node, const std::string& path, const std::string& allowed) {
  RequireScalar(node, path, "a number", allowed);
  double value = 0.0;
  if (!ParseDouble(node.scalar, &value)) Fail(node, path, "expected a number, got " + node.Describe(), allowed);
  if (!std::isfinite(value)) Fail(node, path, "expected a finite number, got " + node.Describe(), allowed);
  return value;
}

double ReadPositive(const YamlNode& node, const std::string& path) {
  static const std::string kAllowed = "a number > 0";
  const double v = ReadNumber(node, path, kAllowed);
  if (!(v > 0.0)) Fail(node, path, node.scalar + " is out of range", kAllowed);
  return v;
}

double ReadNonNegative(const YamlNode& node, const std::string& path) {
  static const std::string kAllowed = "a number >= 0";
  const double v = ReadNumber(node, path, kAllowed);
  if (!(v >= 0.0)) Fail(node, path, node.scalar + " is out of range", kAllowed);
  return v;
}

int64_t ReadNonNegativeInt(const YamlNode& node, const std::string& path) {
  static const std::string kAllowed = "an integer >= 0";
  RequireScalar(node, path, "an integer", kAllowed);
  const std::string& s = node.scalar;
  int64_t v = 0;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec == std::errc::result_out_of_range) Fail(node, path, s + " is out of range", kAllowed);
  if (ec != std::errc() || ptr != s.data() + s.size() || s.empty())
    Fail(node, path, "expected an integer, got " + node.Describe(), kAllowed);
  if (v < 0) Fail(node, path, s + " is out of range", kAllowed);
  return v;
}

uint64_t ReadUint64(const YamlNode& node, const std::string& path) {
  static const std::string kAllowed = "an integer in [0, 18446744073709551615]";
  RequireScalar(node, path, "an integer", kAllowed);
  const std::string& s = node.scalar;
  if (!s.empty() && s[0] == '-') Fail(node, path, s + " is out of range", kAllowed);
  uint64_t v = 0;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec == std::errc::result_out_of_range) Fail(node, path, s + " is out of range", kAllowed);
  if (ec != std::errc() || ptr != s.data() + s.size() || s.empty())
    Fail(node, path, "expected an integer, got " + node.Describe(), kAllowed);
  return v;
}

bool ReadBool(const YamlNode& node, const std::string& path) {
  static const std::string kAllowed = "true, false";
  RequireScalar(node, path, "true or false", kAllowed);
  if (node.scalar == "true") return true;
  if (node.scalar == "false") return false;
  Fail(node, path, "expected true or false, got " + node.Describe(), kAllowed);
}

std::string ReadString(const YamlNode& node, const std::string& path, const std::string& allowed) {
  if (node.kind != YamlNode::Kind::kScalar) Fail(node, path, "expected a string, got " + node.Describe(), allowed);
  if (node.scalar.empty()) Fail(node, path, "must not be empty", allowed);
  return node.scalar;
}

size_t ReadEnum(const YamlNode& node, const std::string& path, std::initializer_list<const char*> choices) {
  std::string list;
  for (const char* c : choices) list += (list.empty() ? "" : ", ") + std::string(c);
  if (node.kind != YamlNode::Kind::kScalar)
    Fail(node, path, "expected one of the names, got " + node.Describe(), list);
  size_t i = 0;
  for (const char* c : choices) {
    if (node.scalar == c) return i;
    ++i;
  }
  Fail(node, path, node.Describe() + " is not a valid choice", list);
}

const std::vector<YamlNode>& ReadSequence(const YamlNode& node, const std::string& path,
                                          const std::string& allowed) {
  if (node.kind != YamlNode::Kind::kSequence) Fail(node, path, "expected a sequence, got " + node.Describe(), allowed);
  return node.items;
}

std::vector<double> ReadNumberList(const YamlNode& node, const std::string& path, const std::string& allowed) {
  const auto& items = ReadSequence(node, path, allowed);
  std::vector<double> values;
  for (size_t i = 0; i < items.size(); ++i) values.push_back(ReadNumber(items[i], IndexPath(path, i), allowed));
  return values;
}

Vec3 ReadVec3(const YamlNode& node, const std::string& path) {
  static const std::string kAllowed = "[x, y, z], three numbers [m]";
  const auto& items = ReadSequence(node, path, kAllowed);
  if (items.size() != 3)
    Fail(node, path, "expected 3 numbers, got " + std::to_string(items.size()), kAllowed);
  Vec3 v;
  for (int i = 0; i < 3; ++i) v[i] = ReadNumber(items[i], IndexPath(path, i), kAllowed);
  return v;
}

std::string FormatDouble(double value) {
  char buffer[64];
  auto [ptr, ec] = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, ptr);
}

}  // namespace internal
}  // namespace shapeprobe::sim
