// Internal to sim/scenario.cc: a YAML document read into a small tree whose every node knows where it came
// from ("file:line:col" or "--set key=value"), and checked accessors that throw ScenarioError naming that
// place, the key path and what is allowed. yaml-cpp is used only as the event parser, so that
//  - aliases are expanded under a node budget (a "billion laughs" document is rejected, not expanded),
//  - duplicate keys, non-scalar keys, tags and multi-document streams are rejected with their position,
//  - plain and quoted scalars stay distinguishable ("1" is a string, 1 is a number).
#pragma once

#include <cstdint>
#include <initializer_list>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/geometry.h"

namespace shapeprobe::sim::internal {

/// Largest number of nodes a document may have after alias expansion.
constexpr int64_t kMaxYamlNodes = 100000;
/// Deepest nesting of maps and sequences accepted.
constexpr int kMaxYamlDepth = 64;
/// Largest scenario file accepted [bytes].
constexpr int64_t kMaxYamlBytes = 4 << 20;

struct YamlNode {
  enum class Kind { kNull, kScalar, kSequence, kMap };
  Kind kind = Kind::kNull;
  std::string where;   ///< "file:line:col" (1-based) or "--set key.path=value"
  std::string scalar;  ///< kScalar: the text
  bool quoted = false; ///< kScalar: written in quotes (or a block scalar); never a number then
  std::vector<YamlNode> items;                          ///< kSequence
  std::vector<std::pair<YamlNode, YamlNode>> entries;  ///< kMap, file order; keys are scalars

  /// The value of `key` in a map, or nullptr.
  YamlNode* Find(std::string_view key);
  const YamlNode* Find(std::string_view key) const;
  /// Number of nodes in this subtree (this one included).
  int64_t Count() const;
  /// "a number 1.5", "a string \"abc\"", "a map", ... for messages.
  std::string Describe() const;
};

/// Parses one YAML document. `file` names positions ("file:line:col"); when `fixed_where` is not empty every
/// node gets it instead (used for --set values, which have no useful positions).
/// An empty document (nothing but comments and blanks) yields a kNull node.
/// @throws ScenarioError on syntax errors, binary data, multiple documents, tags, duplicate keys, non-scalar
///         keys, too deep nesting, and aliases that expand the document beyond kMaxYamlNodes.
YamlNode ParseYaml(const std::string& text, const std::string& file, const std::string& fixed_where = "");

/// Reads `path` (at most kMaxYamlBytes) and checks that it is UTF-8 text without NUL or control characters.
/// @throws ScenarioError naming the first offending byte's line and column.
std::string ReadTextFile(const std::string& path);

/// Joins a key path: JoinPath("omega", "ball") == "omega.ball", JoinPath("", "a") == "a".
std::string JoinPath(const std::string& parent, const std::string& key);
/// Index within a sequence: IndexPath("interior_points", 2) == "interior_points[2]".
std::string IndexPath(const std::string& parent, size_t index);

/// A map node whose keys are checked against an allowed set on construction (the first key in file order
/// that is not allowed is reported together with the allowed keys).
class MapReader {
 public:
  /// @throws ScenarioError when `node` is not a map or has a key outside `allowed`.
  MapReader(const YamlNode& node, std::string path, std::vector<std::string> allowed);
  /// The value of `key` or nullptr. @pre key is one of the allowed keys.
  const YamlNode* Find(const std::string& key) const;
  /// The value of `key`. @throws ScenarioError at this map's position when absent.
  const YamlNode& Require(const std::string& key, const std::string& allowed) const;
  bool Has(const std::string& key) const { return Find(key) != nullptr; }
  /// The key node of `key` (for errors about the key rather than its value) or nullptr.
  const YamlNode* FindKey(const std::string& key) const;
  const YamlNode& node() const { return node_; }
  const std::string& path() const { return path_; }
  std::string Child(const std::string& key) const { return JoinPath(path_, key); }

 private:
  const YamlNode& node_;
  std::string path_;
  std::vector<std::string> allowed_;
};

/// Checked scalar conversions. `allowed` describes the valid values for the message.
[[noreturn]] void Fail(const YamlNode& node, const std::string& path, const std::string& problem,
                       const std::string& allowed = "");
double ReadNumber(const YamlNode& node, const std::string& path, const std::string& allowed);
/// A finite number with lo < value (strict) or lo <= value; `allowed` is built from the bounds.
double ReadPositive(const YamlNode& node, const std::string& path);
double ReadNonNegative(const YamlNode& node, const std::string& path);
int64_t ReadNonNegativeInt(const YamlNode& node, const std::string& path);
uint64_t ReadUint64(const YamlNode& node, const std::string& path);
bool ReadBool(const YamlNode& node, const std::string& path);
std::string ReadString(const YamlNode& node, const std::string& path, const std::string& allowed);
/// One of `choices`; returns its index.
size_t ReadEnum(const YamlNode& node, const std::string& path, std::initializer_list<const char*> choices);
Vec3 ReadVec3(const YamlNode& node, const std::string& path);
std::vector<double> ReadNumberList(const YamlNode& node, const std::string& path, const std::string& allowed);
/// A sequence node's items. @throws ScenarioError when not a sequence.
const std::vector<YamlNode>& ReadSequence(const YamlNode& node, const std::string& path,
                                          const std::string& allowed);

/// Formats a double as the shortest text that reads back to the same value ("0.1", "2", "1e-05").
std::string FormatDouble(double value);

}  // namespace shapeprobe::sim::internal
