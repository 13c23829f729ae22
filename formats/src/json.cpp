// JSON value and serialiser; the strict RFC 8259 parsing is nlohmann::json's (see boldcast/json.h).
#include "boldcast/json.h"

#include "boldcast/error.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <iterator>
#include <string>
#include <system_error>
#include <unordered_set>
#include <vector>
#if defined(__EMSCRIPTEN__)
#include <cstdio>  // shortestRoundTrip()
#include <cstdlib>
#endif

#include <nlohmann/json.hpp>

namespace boldcast {

namespace {

constexpr int kMaxDepth = 256;
constexpr size_t kLinearLimit = 16;  // objects with more keys find duplicates through a hash set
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

#if defined(__EMSCRIPTEN__)
// emscripten 3.1.6's libc++ has no std::to_chars(double): its shortest round-trip form by
// hand. The fewest significant digits that read back as v (printf rounds correctly, so the
// first count that round-trips gives to_chars' digits), written as %f or %e would, whichever
// is shorter, %f on a tie, as to_chars chooses.
struct ShortestChars {
    char* ptr;
};
ShortestChars shortestRoundTrip(char* first, char* last, double v) {
    char sci[40];
    int n = 0;
    for (int digits = 1; digits <= 17; ++digits) {
        n = std::snprintf(sci, sizeof sci, "%.*e", digits - 1, v);
        if (std::strtod(sci, nullptr) == v) break;
    }
    const bool negative = sci[0] == '-';
    const char* e = std::strchr(sci, 'e');
    const long exponent = std::strtol(e + 1, nullptr, 10);
    std::string digits;
    for (const char* p = sci + negative; p != e; ++p)
        if (*p != '.') digits += *p;
    std::string fixed;
    if (exponent < 0) {
        fixed = "0." + std::string(static_cast<size_t>(-exponent - 1), '0') + digits;
    } else if (digits.size() <= static_cast<size_t>(exponent) + 1) {
        // An integer: to_chars writes its exact digits (as %.0f), not the shortest ones padded.
        char whole[320];
        std::snprintf(whole, sizeof whole, "%.0f", std::fabs(v));
        fixed = whole;
    } else {
        fixed = digits.substr(0, static_cast<size_t>(exponent) + 1) + "." + digits.substr(static_cast<size_t>(exponent) + 1);
    }
    const size_t sciSize = static_cast<size_t>(n) - negative;
    std::string s = negative ? "-" : "";
    s += fixed.size() <= sciSize ? fixed : std::string(sci + negative, sciSize);
    const size_t size = std::min(s.size(), static_cast<size_t>(last - first));
    std::memcpy(first, s.data(), size);
    return {first + size};
}
#endif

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
#if defined(__EMSCRIPTEN__)
    const auto r = shortestRoundTrip(buf, buf + sizeof buf, v);
#else
    const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip form
#endif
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

namespace {

// A pointer into the text that also publishes how far nlohmann's lexer has read,
// so the handler can name the byte offset of an opening bracket or a key.
struct TrackedChar {
    using iterator_category = std::forward_iterator_tag;
    using value_type = char;
    using difference_type = std::ptrdiff_t;
    using pointer = const char*;
    using reference = const char&;

    const char* p;
    const char** readTo;

    reference operator*() const { return *p; }
    TrackedChar& operator++() {
        *readTo = ++p;
        return *this;
    }
    TrackedChar operator++(int) {
        TrackedChar old = *this;
        ++*this;
        return old;
    }
    bool operator==(const TrackedChar& o) const { return p == o.p; }
    bool operator!=(const TrackedChar& o) const { return p != o.p; }
};

bool isDigit(char c) { return c >= '0' && c <= '9'; }
bool isHex(char c) { return isDigit(c) || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F'); }

}  // namespace

Json Json::parse(const std::string& text, const std::string& name) {
    // nlohmann's SAX parser checks the grammar, decodes strings and numbers; this handler
    // builds the value, enforces the depth limit and unique keys, and turns nlohmann's
    // errors into messages that name the byte where the problem starts. A local class of a
    // member function may fill arr_/obj_ directly.
    struct Handler {
        using binary_t = nlohmann::json::binary_t;

        const std::string& s;
        const std::string& name;
        const char* readTo;  // one past the last byte the lexer took from the text

        struct Frame {
            Json* container;
            std::string key;                   // objects: the key of the member being read
            std::unordered_set<std::string> seen;  // objects: filled once they pass kLinearLimit keys
        };
        Json root;
        std::vector<Frame> stack;
        bool rootDone = false;

        size_t offsetRead() const { return static_cast<size_t>(readTo - s.data()); }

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

        // Where the value goes: the root, the open array, or the open object under its key.
        Json* place(Json v) {
            if (stack.empty()) {
                root = std::move(v);
                rootDone = true;
                return &root;
            }
            Frame& f = stack.back();
            if (f.container->type_ == Type::Array) {
                f.container->arr_.push_back(std::move(v));
                return &f.container->arr_.back();
            }
            f.container->obj_.emplace_back(std::move(f.key), std::move(v));
            return &f.container->obj_.back().second;
        }
        bool open(Json v) {
            if (stack.size() >= static_cast<size_t>(kMaxDepth))
                fail(offsetRead() - 1, "nesting depth exceeds the limit of " + std::to_string(kMaxDepth));
            Json* c = place(std::move(v));
            rootDone = false;
            stack.push_back(Frame{c, {}, {}});
            return true;
        }
        bool close() {
            stack.pop_back();
            rootDone = stack.empty();
            return true;
        }

        bool scalar(Json v) {
            place(std::move(v));
            return true;
        }
        bool null() { return scalar(Json()); }
        bool boolean(bool b) { return scalar(Json(b)); }
        // nlohmann reports "-0" as the signed integer 0: keep its sign.
        bool number_integer(int64_t v) { return scalar(Json(v == 0 ? -0.0 : static_cast<double>(v))); }
        bool number_unsigned(uint64_t v) { return scalar(Json(static_cast<double>(v))); }
        bool number_float(double v, const std::string&) { return scalar(Json(v)); }
        bool string(std::string& v) { return scalar(Json(std::move(v))); }
        bool binary(binary_t&) { return false; }  // JSON text has no binary values
        bool start_object(size_t) { return open(Json::object()); }
        bool end_object() { return close(); }
        bool start_array(size_t) { return open(Json::array()); }
        bool end_array() { return close(); }

        bool key(std::string& k) {
            Frame& f = stack.back();
            auto& members = f.container->obj_;
            bool dup = false;
            if (members.size() < kLinearLimit) {
                for (const auto& m : members) dup = dup || m.first == k;
                if (!dup && members.size() + 1 == kLinearLimit) {
                    for (const auto& m : members) f.seen.insert(m.first);
                    f.seen.insert(k);
                }
            } else {
                dup = !f.seen.insert(k).second;
            }
            if (dup) {
                std::string quoted;
                appendEscaped(quoted, k);
                fail(stringStart(offsetRead() - 1), "duplicate object key " + quoted);
            }
            f.key = std::move(k);
            return true;
        }

        // The opening quote of the string whose closing quote (or end) is at `end`: the
        // nearest quote before it that no backslash escapes (UTF-8 bytes are never '"').
        size_t stringStart(size_t end) const {
            for (size_t i = end; i-- > 0;) {
                if (s[i] != '"') continue;
                size_t slashes = 0;
                while (i > slashes && s[i - 1 - slashes] == '\\') ++slashes;
                if (slashes % 2 == 0) return i;
            }
            return 0;
        }

        // The start of the number token that holds byte `at`, found by lexing forward, as
        // greedily as nlohmann does, from the start of the run of number characters around
        // it; `leadingZero` is set where it follows a "0" or "-0" token directly (nlohmann
        // splits "012" into "0" and "12").
        size_t numberStart(size_t at, bool& leadingZero) const {
            auto numberChar = [&](size_t i) {
                const char c = s[i];
                return isDigit(c) || c == '-' || c == '+' || c == '.' || c == 'e' || c == 'E';
            };
            auto digitAt = [&](size_t i) { return i < s.size() && isDigit(s[i]); };
            auto charAt = [&](size_t i, const char* set) { return i < s.size() && std::strchr(set, s[i]); };
            size_t p = at;
            while (p > 0 && numberChar(p - 1)) --p;
            while (s[p] != '-' && !isDigit(s[p])) ++p;
            size_t prevStart = std::string::npos;
            for (;;) {
                const size_t start = p;
                if (s[p] == '-') ++p;
                if (digitAt(p) && s[p] == '0') {
                    ++p;
                } else {
                    while (digitAt(p)) ++p;
                }
                if (charAt(p, ".")) {
                    ++p;
                    while (digitAt(p)) ++p;
                }
                if (charAt(p, "eE")) {
                    ++p;
                    if (charAt(p, "+-")) ++p;
                    while (digitAt(p)) ++p;
                }
                if (p > at) {
                    leadingZero = prevStart != std::string::npos && s[start] != '-' && s[start - 1] == '0' &&
                                  (start - prevStart == 1 || (start - prevStart == 2 && s[prevStart] == '-'));
                    return start;
                }
                prevStart = start;
            }
        }

        // A token nlohmann did not expect at `at`; `context` is its parser state.
        [[noreturn]] void unexpected(size_t at, const std::string& context) const {
            const char c = at < s.size() ? s[at] : '\0';
            const std::string got = ", got " + describe(at);
            if (context == "object key") {
                if (c == '}') fail(at, "trailing comma before '}' is not allowed");
                fail(at, "expected string object key" + got);
            }
            if (context == "object separator") fail(at, "expected ':' after object key" + got);
            if (context == "array") fail(at, "expected ',' or ']' after array element" + got);
            if (context == "object") fail(at, "expected ',' or '}' after object member" + got);
            if (rootDone) fail(at, "unexpected " + describe(at) + " after the JSON value");
            if (at >= s.size()) fail(at, "expected a JSON value" + got);
            if (c == ']' && !stack.empty() && stack.back().container->type_ == Type::Array)
                fail(at, "trailing comma before ']' is not allowed");  // "[]" never gets here
            fail(at, "expected a JSON value (object, array, string, number, true, false or null)" + got);
        }

        // The start of the complete token that ends at `last`.
        size_t tokenStart(size_t last, bool& leadingZero) const {
            if (last >= s.size()) return last;
            const char c = s[last];
            if (isDigit(c)) return numberStart(last, leadingZero);
            if (c == '"') return stringStart(last);
            if (c == 'l') return last - 3;                                    // null
            if (c == 'e') return s.compare(last - 3, 4, "true") == 0 ? last - 3 : last - 4;  // true, false
            return last;  // one-byte token
        }

        // The start of the literal nlohmann was reading when it met `last`, if it was one.
        size_t literalStart(size_t last, const char*& word) const {
            for (const char* w : {"true", "false", "null"}) {
                for (size_t i = 1; w[i] && i <= last; ++i) {
                    if (s.compare(last - i, i, w, i) == 0 && (last >= s.size() || s[last] != w[i])) {
                        word = w;
                        return last - i;
                    }
                }
            }
            return std::string::npos;
        }

        // nlohmann met a fault inside the token that starts at the returned offset.
        size_t faultyTokenStart(size_t last, const std::string& what, bool& leadingZero) const {
            if (what.find("invalid literal") != std::string::npos) {
                const char* word = nullptr;
                const size_t start = literalStart(last, word);
                return start == std::string::npos ? last : start;
            }
            if (what.find("invalid string") != std::string::npos) return stringStart(last);
            if (what.find("invalid number") != std::string::npos) return numberStart(last - 1, leadingZero);
            return last;
        }

        [[noreturn]] void lexerError(size_t last, const std::string& what, const std::string& context) const {
            // A token that may not stand here at all is named by its first byte, before any
            // fault inside it: only a value where a value may start, or a key, is read further.
            bool leadingZero = false;
            const size_t start = faultyTokenStart(last, what, leadingZero);
            if (leadingZero) fail(start - 1, "leading zeros are not allowed in numbers");
            const bool readsOn = (context == "value" && !rootDone) || (context == "object key" && s[start] == '"');
            if (!readsOn) unexpected(start, context);
            const bool atEnd = last >= s.size();
            if (what.find("invalid literal") != std::string::npos) {
                if (start == last) unexpected(last, context);
                const char* word = nullptr;
                literalStart(last, word);
                fail(start, std::string("invalid literal, expected '") + word + "'");
            }
            if (what.find("missing closing quote") != std::string::npos)
                fail(stringStart(last), "unterminated string");
            if (what.find("control character") != std::string::npos)
                fail(last, "unescaped control character " + describe(last) + " in string (use a \\u escape)");
            if (what.find("forbidden character after backslash") != std::string::npos) {
                if (atEnd) fail(last - 1, "unterminated escape sequence in string");
                fail(last - 1, "invalid escape sequence in string: backslash followed by " + describe(last));
            }
            if (what.find("must be followed by 4 hex digits") != std::string::npos) {
                size_t u = last - 1;
                while (isHex(s[u])) --u;  // back to the 'u'
                if (u + 5 > s.size()) fail(u - 1, "invalid \\u escape: expected 4 hex digits");
                fail(u - 1, "invalid \\u escape: expected 4 hex digits, got " + describe(last));
            }
            if (what.find("must be followed by U+DC00..U+DFFF") != std::string::npos) {
                // Either a complete \uXXXX that is no low surrogate ends at `last`, or the
                // high surrogate stands alone (then `last` is just past it, or past its '\').
                const bool second = last >= 11 && s[last - 5] == '\\' && s[last - 4] == 'u';
                if (second)
                    fail(last - 5, "invalid \\u escape: high surrogate \\u" + s.substr(last - 9, 4) +
                                       " must be followed by a low surrogate \\uDC00-\\uDFFF, got \\u" +
                                       s.substr(last - 3, 4));
                const size_t high = s[last - 1] == '\\' ? last - 7 : last - 6;
                fail(high, "invalid \\u escape: lone high surrogate \\u" + s.substr(high + 2, 4) +
                               " (expected a following low surrogate \\uDC00-\\uDFFF)");
            }
            if (what.find("must follow U+D800..U+DBFF") != std::string::npos)
                fail(last - 5, "invalid \\u escape: lone low surrogate \\u" + s.substr(last - 3, 4));
            if (what.find("ill-formed UTF-8") != std::string::npos) fail(utf8Start(last), utf8Problem(last));
            if (what.find("expected digit after '-'") != std::string::npos)
                fail(last, "expected digit after '-', got " + describe(last));
            if (what.find("expected digit after '.'") != std::string::npos)
                fail(last, "expected digit after decimal point, got " + describe(last));
            if (what.find("exponent") != std::string::npos)
                fail(last, "expected digit in exponent, got " + describe(last));
            fail(last, what);
        }

        // The lead byte of the UTF-8 sequence that the bad byte at `last` belongs to: the bad
        // byte itself where it stands where a sequence should start.
        size_t utf8Start(size_t last) const {
            size_t lead = last;
            while (lead > 0 && (static_cast<unsigned char>(s[lead - 1]) & 0xC0) == 0x80) --lead;
            if (lead == 0) return last;
            const auto c = static_cast<unsigned char>(s[lead - 1]);
            const size_t length = c >= 0xF0 ? 4 : c >= 0xE0 ? 3 : c >= 0xC0 ? 2 : 0;
            return last - (lead - 1) < length ? lead - 1 : last;
        }
        std::string utf8Problem(size_t last) const {
            const size_t start = utf8Start(last);
            if (start == last) return "invalid UTF-8 in string: " + describe(start) + " cannot start a UTF-8 sequence";
            return "invalid UTF-8 in string: bad continuation " + describe(last) + " in the sequence starting with " +
                   describe(start);
        }

        bool parse_error(size_t position, const std::string&, const nlohmann::detail::exception& e) const {
            const size_t last = position - 1;  // the byte the lexer read last (s.size(): the end)
            const std::string what = e.what();
            bool leadingZero = false;
            if (e.id == 406) {  // nlohmann's "number overflow"
                const size_t start = numberStart(last, leadingZero);
                const size_t length = last + 1 - start;
                fail(start, "number " + s.substr(start, std::min<size_t>(length, 40)) + (length > 40 ? "..." : "") +
                                " is out of range (overflows a double)");
            }
            // "... syntax error while parsing CONTEXT - PROBLEM[; last read: '...'][; expected ...]"
            const size_t from = what.find("while parsing ");
            const size_t c0 = from + 14, c1 = from == std::string::npos ? from : what.find(" - ", c0);
            if (c1 == std::string::npos) fail(last, what);  // a message of another form: pass it on
            const std::string context = what.substr(c0, c1 - c0);
            const size_t lastRead = what.find("; last read: '", c1);
            if (lastRead != std::string::npos) lexerError(last, what.substr(c1 + 3, lastRead - c1 - 3), context);
            const size_t at = tokenStart(last, leadingZero);
            if (leadingZero) fail(at - 1, "leading zeros are not allowed in numbers");
            unexpected(at, context);
        }
    };

    Handler h{text, name, text.data(), {}, {}, false};
    // nlohmann skips a byte order mark, which strict JSON does not allow.
    if (!text.empty() && text[0] == '\xEF') h.unexpected(0, "value");
    const char* begin = text.data();
    const char* end = begin + text.size();
    nlohmann::json::sax_parse(TrackedChar{begin, &h.readTo}, TrackedChar{end, &h.readTo}, &h);
    // nlohmann takes a NUL byte for the end of input; the first one ends the value.
    const size_t nul = text.find('\0');
    if (nul != std::string::npos) h.fail(nul, "unexpected " + h.describe(nul) + " after the JSON value");
    return std::move(h.root);
}

}  // namespace boldcast
