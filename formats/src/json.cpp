// JSON value, serialiser and strict RFC 8259 parser (see boldcast/json.h).
#include "boldcast/json.h"

#include "boldcast/error.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <string>
#include <system_error>
#include <unordered_set>

namespace boldcast {

namespace {

constexpr int kMaxDepth = 256;
constexpr double kTwo53 = 9007199254740992.0;  // 2^53: integers below it are exact

const char* typeName(Json::Type t) {
    switch (t) {
        case Json::Type::Null: return "null";
        case Json::Type::Bool: return "bool";
        case Json::Type::Number: return "number";
        case Json::Type::String: return "string";
        case Json::Type::Array: return "array";
        case Json::Type::Object: return "object";
    }
    return "unknown";
}

// A short rendering of a value for error messages (at most ~60 bytes).
std::string preview(const Json& v) {
    std::string s = v.dump();
    if (s.size() > 60) {
        s.resize(57);
        s += "...";
    }
    return s;
}

[[noreturn]] void typeError(const char* accessor, Json::Type expected, const Json& actual) {
    throw Error(std::string("Json::") + accessor + ": expected " + typeName(expected) + ", got " +
                typeName(actual.type()) + " " + preview(actual));
}

void requireType(const char* accessor, Json::Type expected, const Json& v) {
    if (v.type() != expected) typeError(accessor, expected, v);
}

const char kHex[] = "0123456789abcdef";

void appendEscaped(std::string& out, const std::string& s) {
    out += '"';
    for (char ch : s) {
        const auto c = static_cast<unsigned char>(ch);
        switch (c) {
            case '"': out += "\\\""; break;
            case '\\': out += "\\\\"; break;
            case '\n': out += "\\n"; break;
            case '\t': out += "\\t"; break;
            case '\r': out += "\\r"; break;
            case '\b': out += "\\b"; break;
            case '\f': out += "\\f"; break;
            default:
                if (c < 0x20) {
                    out += "\\u00";
                    out += kHex[c >> 4];
                    out += kHex[c & 0xF];
                } else {
                    out += ch;  // printable ASCII and UTF-8 bytes pass through unchanged
                }
        }
    }
    out += '"';
}

void appendNumber(std::string& out, double v) {
    if (!std::isfinite(v)) {
        out += "null";
        return;
    }
    char buf[64];
    if (v == std::floor(v) && std::fabs(v) < kTwo53) {
        if (v == 0.0 && std::signbit(v)) {
            out += "-0";
            return;
        }
        const auto r = std::to_chars(buf, buf + sizeof buf, static_cast<long long>(v));
        out.append(buf, r.ptr);
        return;
    }
    const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip form
    // Normalise the exponent: "1e+300" -> "1e300", "1e-07" -> "1e-7".
    const char* end = r.ptr;
    const char* p = buf;
    while (p != end && *p != 'e') ++p;
    out.append(static_cast<const char*>(buf), p);
    if (p == end) return;
    out += 'e';
    ++p;
    if (*p == '+') {
        ++p;
    } else if (*p == '-') {
        out += '-';
        ++p;
    }
    while (p + 1 < end && *p == '0') ++p;
    out.append(p, end);
}

void newline(std::string& out, int indent, int level) {
    out += '\n';
    out.append(static_cast<size_t>(indent) * static_cast<size_t>(level), ' ');
}

void dumpValue(std::string& out, const Json& v, int indent, int level) {
    switch (v.type()) {
        case Json::Type::Null: out += "null"; return;
        case Json::Type::Bool: out += v.asBool() ? "true" : "false"; return;
        case Json::Type::Number: appendNumber(out, v.asNumber()); return;
        case Json::Type::String: appendEscaped(out, v.asString()); return;
        case Json::Type::Array: {
            const auto& items = v.items();
            if (items.empty()) {
                out += "[]";
                return;
            }
            // Pretty output keeps arrays of numbers, strings and the like on one line
            // (dims, affine rows), so a 4x4 matrix reads as four lines, not twenty.
            bool scalars = true;
            for (const auto& item : items) scalars = scalars && !item.isArray() && !item.isObject();
            if (indent >= 0 && scalars) {
                out += '[';
                for (size_t i = 0; i < items.size(); ++i) {
                    if (i) out += ", ";
                    dumpValue(out, items[i], indent, level + 1);
                }
                out += ']';
                return;
            }
            out += '[';
            bool first = true;
            for (const auto& item : items) {
                if (!first) out += ',';
                first = false;
                if (indent >= 0) newline(out, indent, level + 1);
                dumpValue(out, item, indent, level + 1);
            }
            if (indent >= 0) newline(out, indent, level);
            out += ']';
            return;
        }
        case Json::Type::Object: {
            const auto& members = v.members();
            if (members.empty()) {
                out += "{}";
                return;
            }
            out += '{';
            bool first = true;
            for (const auto& m : members) {
                if (!first) out += ',';
                first = false;
                if (indent >= 0) newline(out, indent, level + 1);
                appendEscaped(out, m.first);
                out += indent >= 0 ? ": " : ":";
                dumpValue(out, m.second, indent, level + 1);
            }
            if (indent >= 0) newline(out, indent, level);
            out += '}';
            return;
        }
    }
}

}  // namespace

Json Json::array() {
    Json j;
    j.type_ = Type::Array;
    return j;
}

Json Json::object() {
    Json j;
    j.type_ = Type::Object;
    return j;
}

bool Json::asBool() const {
    requireType("asBool", Type::Bool, *this);
    return bool_;
}

double Json::asNumber() const {
    requireType("asNumber", Type::Number, *this);
    return num_;
}

int64_t Json::asInt() const {
    requireType("asInt", Type::Number, *this);
    if (!std::isfinite(num_) || num_ != std::floor(num_))
        throw Error("Json::asInt: expected an integer, got number " + preview(*this));
    if (std::fabs(num_) >= kTwo53)
        throw Error("Json::asInt: number " + preview(*this) +
                    " is outside the exactly representable integer range (|value| < 2^53)");
    return static_cast<int64_t>(num_);
}

const std::string& Json::asString() const {
    requireType("asString", Type::String, *this);
    return str_;
}

void Json::push(Json v) {
    requireType("push", Type::Array, *this);
    arr_.push_back(std::move(v));
}

size_t Json::size() const {
    if (type_ == Type::Array) return arr_.size();
    if (type_ == Type::Object) return obj_.size();
    throw Error(std::string("Json::size: expected array or object, got ") + typeName(type_) +
                " " + preview(*this));
}

const Json& Json::operator[](size_t i) const {
    requireType("operator[](index)", Type::Array, *this);
    if (i >= arr_.size())
        throw Error("Json: array index " + std::to_string(i) + " out of range (array size " +
                    std::to_string(arr_.size()) + ")");
    return arr_[i];
}

const std::vector<Json>& Json::items() const {
    requireType("items", Type::Array, *this);
    return arr_;
}

void Json::set(const std::string& key, Json v) {
    requireType("set", Type::Object, *this);
    for (auto& m : obj_) {
        if (m.first == key) {
            m.second = std::move(v);
            return;
        }
    }
    obj_.emplace_back(key, std::move(v));
}

bool Json::has(const std::string& key) const { return find(key) != nullptr; }

const Json& Json::operator[](const std::string& key) const {
    const Json* v = find(key);
    if (!v) {
        std::string quoted;
        appendEscaped(quoted, key);
        throw Error("Json: missing key " + quoted);
    }
    return *v;
}

const Json* Json::find(const std::string& key) const {
    requireType("find", Type::Object, *this);
    for (const auto& m : obj_)
        if (m.first == key) return &m.second;
    return nullptr;
}

const std::vector<std::pair<std::string, Json>>& Json::members() const {
    requireType("members", Type::Object, *this);
    return obj_;
}

std::string Json::dump(int indent) const {
    std::string out;
    dumpValue(out, *this, indent, 0);
    return out;
}

bool Json::operator==(const Json& other) const {
    if (type_ != other.type_) return false;
    switch (type_) {
        case Type::Null: return true;
        case Type::Bool: return bool_ == other.bool_;
        case Type::Number: return num_ == other.num_;
        case Type::String: return str_ == other.str_;
        case Type::Array: return arr_ == other.arr_;
        case Type::Object: return obj_ == other.obj_;
    }
    return false;
}

Json Json::parse(const std::string& text, const std::string& name) {
    // A local class of a member function has the member function's access, so the
    // parser can fill arr_/obj_ directly (no quadratic key lookups on large objects).
    struct Parser {
        const std::string& s;
        const std::string& name;
        size_t pos = 0;

        [[noreturn]] void fail(size_t at, const std::string& what) const {
            size_t line = 1, lineStart = 0;
            for (size_t i = 0; i < at && i < s.size(); ++i) {
                if (s[i] == '\n') {
                    ++line;
                    lineStart = i + 1;
                }
            }
            throw Error(name + ": offset " + std::to_string(at) + " (line " + std::to_string(line) +
                        ", column " + std::to_string(at - lineStart + 1) + "): " + what);
        }

        std::string describe(size_t at) const {
            if (at >= s.size()) return "end of input";
            const auto c = static_cast<unsigned char>(s[at]);
            if (c > 0x20 && c < 0x7F) return std::string("'") + s[at] + "'";
            std::string r = "byte 0x";
            r += kHex[c >> 4];
            r += kHex[c & 0xF];
            return r;
        }

        [[noreturn]] void expected(const std::string& what) const {
            fail(pos, "expected " + what + ", got " + describe(pos));
        }

        void skipWs() {
            while (pos < s.size()) {
                const char c = s[pos];
                if (c != ' ' && c != '\t' && c != '\n' && c != '\r') break;
                ++pos;
            }
        }

        bool peekIs(char c) const { return pos < s.size() && s[pos] == c; }

        Json value(int depth) {
            skipWs();
            if (pos >= s.size()) expected("a JSON value");
            switch (s[pos]) {
                case '{': return object(depth + 1);
                case '[': return array(depth + 1);
                case '"': return Json(string());
                case 't': literal("true"); return Json(true);
                case 'f': literal("false"); return Json(false);
                case 'n': literal("null"); return Json();
                default:
                    if (s[pos] == '-' || (s[pos] >= '0' && s[pos] <= '9')) return Json(number());
                    expected("a JSON value (object, array, string, number, true, false or null)");
            }
        }

        void literal(const char* word) {
            const size_t start = pos;
            for (const char* w = word; *w; ++w, ++pos) {
                if (pos >= s.size() || s[pos] != *w)
                    fail(start, std::string("invalid literal, expected '") + word + "'");
            }
        }

        void checkDepth(int depth) const {
            if (depth > kMaxDepth)
                fail(pos, "nesting depth exceeds the limit of " + std::to_string(kMaxDepth));
        }

        Json array(int depth) {
            checkDepth(depth);
            ++pos;  // '['
            Json a = Json::array();
            skipWs();
            if (peekIs(']')) {
                ++pos;
                return a;
            }
            for (;;) {
                a.arr_.push_back(value(depth));
                skipWs();
                if (peekIs(',')) {
                    ++pos;
                    skipWs();
                    if (peekIs(']')) fail(pos, "trailing comma before ']' is not allowed");
                    continue;
                }
                if (peekIs(']')) {
                    ++pos;
                    return a;
                }
                expected("',' or ']' after array element");
            }
        }

        Json object(int depth) {
            checkDepth(depth);
            ++pos;  // '{'
            Json o = Json::object();
            skipWs();
            if (peekIs('}')) {
                ++pos;
                return o;
            }
            std::unordered_set<std::string> seen;  // used once the object grows past a few keys
            constexpr size_t kLinearLimit = 16;
            for (;;) {
                skipWs();
                if (!peekIs('"')) {
                    if (peekIs('}')) fail(pos, "trailing comma before '}' is not allowed");
                    expected("string object key");
                }
                const size_t keyPos = pos;
                std::string key = string();
                bool dup = false;
                if (o.obj_.size() < kLinearLimit) {
                    for (const auto& m : o.obj_)
                        if (m.first == key) dup = true;
                    if (!dup && o.obj_.size() + 1 == kLinearLimit) {
                        for (const auto& m : o.obj_) seen.insert(m.first);
                        seen.insert(key);
                    }
                } else {
                    dup = !seen.insert(key).second;
                }
                if (dup) {
                    std::string quoted;
                    appendEscaped(quoted, key);
                    fail(keyPos, "duplicate object key " + quoted);
                }
                skipWs();
                if (!peekIs(':')) expected("':' after object key");
                ++pos;
                Json v = value(depth);
                o.obj_.emplace_back(std::move(key), std::move(v));
                skipWs();
                if (peekIs(',')) {
                    ++pos;
                    continue;
                }
                if (peekIs('}')) {
                    ++pos;
                    return o;
                }
                expected("',' or '}' after object member");
            }
        }

        static int hexValue(char c) {
            if (c >= '0' && c <= '9') return c - '0';
            if (c >= 'a' && c <= 'f') return c - 'a' + 10;
            if (c >= 'A' && c <= 'F') return c - 'A' + 10;
            return -1;
        }

        // Reads the 4 hex digits of a \u escape; pos is at the backslash.
        unsigned hex4() {
            const size_t at = pos;
            if (pos + 6 > s.size())
                fail(at, "invalid \\u escape: expected 4 hex digits");
            unsigned v = 0;
            for (size_t i = pos + 2; i < pos + 6; ++i) {
                const int h = hexValue(s[i]);
                if (h < 0) fail(at, "invalid \\u escape: expected 4 hex digits, got " + describe(i));
                v = (v << 4) | static_cast<unsigned>(h);
            }
            pos += 6;
            return v;
        }

        static void appendUtf8(std::string& out, unsigned cp) {
            if (cp < 0x80) {
                out += static_cast<char>(cp);
            } else if (cp < 0x800) {
                out += static_cast<char>(0xC0 | (cp >> 6));
                out += static_cast<char>(0x80 | (cp & 0x3F));
            } else if (cp < 0x10000) {
                out += static_cast<char>(0xE0 | (cp >> 12));
                out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
                out += static_cast<char>(0x80 | (cp & 0x3F));
            } else {
                out += static_cast<char>(0xF0 | (cp >> 18));
                out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
                out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
                out += static_cast<char>(0x80 | (cp & 0x3F));
            }
        }

        unsigned char byteAt(size_t i) const { return static_cast<unsigned char>(s[i]); }

        // Validates one multi-byte UTF-8 sequence at pos (lead byte >= 0x80), appends it.
        void utf8(std::string& out) {
            const size_t start = pos;
            const unsigned char c = byteAt(pos);
            size_t len = 0;
            unsigned char lo = 0x80, hi = 0xBF;  // allowed range of the second byte
            if (c >= 0xC2 && c <= 0xDF) {
                len = 2;
            } else if (c >= 0xE0 && c <= 0xEF) {
                len = 3;
                if (c == 0xE0) lo = 0xA0;       // no overlong forms
                else if (c == 0xED) hi = 0x9F;  // no UTF-16 surrogates
            } else if (c >= 0xF0 && c <= 0xF4) {
                len = 4;
                if (c == 0xF0) lo = 0x90;
                else if (c == 0xF4) hi = 0x8F;  // nothing above U+10FFFF
            } else {
                fail(start, "invalid UTF-8 in string: " + describe(start) +
                                " cannot start a UTF-8 sequence");
            }
            for (size_t k = 1; k < len; ++k) {
                const size_t i = start + k;
                const unsigned char l = k == 1 ? lo : 0x80, h = k == 1 ? hi : 0xBF;
                if (i >= s.size() || byteAt(i) < l || byteAt(i) > h)
                    fail(start, "invalid UTF-8 in string: bad continuation " + describe(i) +
                                    " in the sequence starting with " + describe(start));
            }
            out.append(s, start, len);
            pos = start + len;
        }

        std::string string() {
            const size_t open = pos;
            ++pos;  // opening quote
            std::string out;
            for (;;) {
                // Copy the run of plain printable ASCII in one go.
                const size_t runStart = pos;
                while (pos < s.size()) {
                    const unsigned char c = byteAt(pos);
                    if (c == '"' || c == '\\' || c < 0x20 || c >= 0x80) break;
                    ++pos;
                }
                out.append(s, runStart, pos - runStart);
                if (pos >= s.size()) fail(open, "unterminated string");
                const unsigned char c = byteAt(pos);
                if (c == '"') {
                    ++pos;
                    return out;
                }
                if (c < 0x20)
                    fail(pos, "unescaped control character " + describe(pos) +
                                  " in string (use a \\u escape)");
                if (c >= 0x80) {
                    utf8(out);
                    continue;
                }
                escape(out);
            }
        }

        // pos is at a backslash inside a string.
        void escape(std::string& out) {
            if (pos + 1 >= s.size()) fail(pos, "unterminated escape sequence in string");
            const char e = s[pos + 1];
            switch (e) {
                case '"': out += '"'; break;
                case '\\': out += '\\'; break;
                case '/': out += '/'; break;
                case 'b': out += '\b'; break;
                case 'f': out += '\f'; break;
                case 'n': out += '\n'; break;
                case 'r': out += '\r'; break;
                case 't': out += '\t'; break;
                case 'u': {
                    const size_t at = pos;
                    unsigned cp = hex4();
                    if (cp >= 0xDC00 && cp <= 0xDFFF)
                        fail(at, "invalid \\u escape: lone low surrogate \\u" +
                                     s.substr(at + 2, 4));
                    if (cp >= 0xD800 && cp <= 0xDBFF) {
                        if (pos + 1 >= s.size() || s[pos] != '\\' || s[pos + 1] != 'u')
                            fail(at, "invalid \\u escape: lone high surrogate \\u" +
                                         s.substr(at + 2, 4) +
                                         " (expected a following low surrogate \\uDC00-\\uDFFF)");
                        const size_t at2 = pos;
                        const unsigned low = hex4();
                        if (low < 0xDC00 || low > 0xDFFF)
                            fail(at2, "invalid \\u escape: high surrogate \\u" +
                                          s.substr(at + 2, 4) +
                                          " must be followed by a low surrogate \\uDC00-\\uDFFF, got \\u" +
                                          s.substr(at2 + 2, 4));
                        cp = 0x10000 + ((cp - 0xD800) << 10) + (low - 0xDC00);
                    }
                    appendUtf8(out, cp);
                    return;  // hex4 advanced pos
                }
                default:
                    fail(pos, "invalid escape sequence in string: backslash followed by " +
                                  describe(pos + 1));
            }
            pos += 2;
        }

        bool digitAt(size_t i) const { return i < s.size() && s[i] >= '0' && s[i] <= '9'; }

        double number() {
            const size_t start = pos;
            bool negative = false;
            if (s[pos] == '-') {
                negative = true;
                ++pos;
                if (!digitAt(pos)) expected("digit after '-'");
            }
            const size_t intStart = pos;
            if (s[pos] == '0') {
                ++pos;
                if (digitAt(pos)) fail(intStart, "leading zeros are not allowed in numbers");
            } else {
                while (digitAt(pos)) ++pos;
            }
            const size_t intEnd = pos;
            size_t fracStart = pos, fracEnd = pos;
            if (peekIs('.')) {
                ++pos;
                if (!digitAt(pos)) expected("digit after decimal point");
                fracStart = pos;
                while (digitAt(pos)) ++pos;
                fracEnd = pos;
            }
            long long exp10 = 0;
            if (peekIs('e') || peekIs('E')) {
                ++pos;
                bool expNeg = false;
                if (peekIs('+') || peekIs('-')) {
                    expNeg = s[pos] == '-';
                    ++pos;
                }
                if (!digitAt(pos)) expected("digit in exponent");
                while (digitAt(pos)) {
                    if (exp10 < 1000000000LL) exp10 = exp10 * 10 + (s[pos] - '0');
                    ++pos;
                }
                if (expNeg) exp10 = -exp10;
            }
            double v = 0.0;
            const auto r = std::from_chars(s.data() + start, s.data() + pos, v);
            if (r.ec == std::errc::result_out_of_range) {
                // Overflow or underflow? Value ~ 0.d1d2... x 10^mag with d1 the first
                // significant digit; mag > 0 means |value| >= 1, hence overflow.
                long long mag = 0;
                size_t i = intStart;
                while (i < intEnd && s[i] == '0') ++i;
                if (i < intEnd) {
                    mag = static_cast<long long>(intEnd - i);
                } else {
                    size_t j = fracStart;
                    while (j < fracEnd && s[j] == '0') ++j;
                    mag = -static_cast<long long>(j - fracStart);
                }
                if (mag + exp10 > 0)
                    fail(start, "number " + s.substr(start, std::min<size_t>(pos - start, 40)) +
                                    (pos - start > 40 ? "..." : "") +
                                    " is out of range (overflows a double)");
                return negative ? -0.0 : 0.0;  // underflow rounds to zero
            }
            if (r.ec != std::errc() || r.ptr != s.data() + pos)
                fail(start, "invalid number");  // unreachable: the grammar was checked above
            return v;
        }
    };

    Parser p{text, name};
    Json result = p.value(0);
    p.skipWs();
    if (p.pos != text.size())
        p.fail(p.pos, "unexpected " + p.describe(p.pos) + " after the JSON value");
    return result;
}

}  // namespace boldcast
