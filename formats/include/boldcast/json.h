// A small JSON value: enough to print `info --json` summaries and to store and
// read the .bcv metadata section. Objects keep insertion order so output is
// stable and diffable; numbers print in the shortest form that round-trips.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace boldcast {

class Json {
public:
    enum class Type { Null, Bool, Number, String, Array, Object };

    Json() = default;                       // null
    Json(std::nullptr_t) {}
    Json(bool b) : type_(Type::Bool), bool_(b) {}
    Json(int v) : type_(Type::Number), num_(v) {}
    Json(long v) : type_(Type::Number), num_(static_cast<double>(v)) {}
    Json(long long v) : type_(Type::Number), num_(static_cast<double>(v)) {}
    Json(unsigned v) : type_(Type::Number), num_(v) {}
    Json(unsigned long v) : type_(Type::Number), num_(static_cast<double>(v)) {}
    Json(unsigned long long v) : type_(Type::Number), num_(static_cast<double>(v)) {}
    Json(double v) : type_(Type::Number), num_(v) {}
    Json(const char* s) : type_(Type::String), str_(s) {}
    Json(std::string s) : type_(Type::String), str_(std::move(s)) {}

    static Json array();
    static Json object();
    template <class T>
    static Json arrayOf(const T& values) {
        Json a = array();
        for (const auto& v : values) a.push(Json(v));
        return a;
    }

    Type type() const { return type_; }
    bool isNull() const { return type_ == Type::Null; }
    bool isObject() const { return type_ == Type::Object; }
    bool isArray() const { return type_ == Type::Array; }
    bool isNumber() const { return type_ == Type::Number; }
    bool isString() const { return type_ == Type::String; }
    bool isBool() const { return type_ == Type::Bool; }

    // Accessors throw boldcast::Error naming the expected and actual type.
    bool asBool() const;
    double asNumber() const;
    int64_t asInt() const;  // throws unless the number is integral and fits
    const std::string& asString() const;

    // Arrays
    void push(Json v);
    size_t size() const;  // array or object element count
    const Json& operator[](size_t i) const;  // throws when out of range
    const std::vector<Json>& items() const;

    // Objects (insertion-ordered; setting an existing key replaces its value in place)
    void set(const std::string& key, Json v);
    bool has(const std::string& key) const;
    const Json& operator[](const std::string& key) const;  // throws naming the missing key
    const Json* find(const std::string& key) const;        // nullptr when absent
    const std::vector<std::pair<std::string, Json>>& members() const;

    // Serialisation. indent < 0: compact on one line; otherwise pretty with that many spaces.
    // Non-finite numbers are written as null (JSON has no NaN/Inf).
    std::string dump(int indent = -1) const;
    // Strict RFC 8259 parser (no comments, no trailing commas, depth limit 256).
    // Throws boldcast::Error with the byte offset of the problem and `name` in the message.
    static Json parse(const std::string& text, const std::string& name = "json");

    bool operator==(const Json& other) const;
    bool operator!=(const Json& other) const { return !(*this == other); }

private:
    Type type_ = Type::Null;
    bool bool_ = false;
    double num_ = 0.0;
    std::string str_;
    std::vector<Json> arr_;
    std::vector<std::pair<std::string, Json>> obj_;
};

}  // namespace boldcast
