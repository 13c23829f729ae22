// Errors thrown by the boldcast libraries and caught only in main().
// Every message names the file, the field and the offending value, so a user
// can act on it without a debugger: "scan.nii: dim[0] = 9: must be 1..7".
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace boldcast {

class Error : public std::runtime_error {
public:
    explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// A problem with the content of an input file (or a flag): file, field, value, why.
class FormatError : public Error {
public:
    FormatError(std::string file, std::string field, std::string value, const std::string& reason)
        : Error(compose(file, field, value, reason)),
          file_(std::move(file)), field_(std::move(field)), value_(std::move(value)) {}

    const std::string& file() const { return file_; }
    const std::string& field() const { return field_; }
    const std::string& value() const { return value_; }

private:
    static std::string compose(const std::string& file, const std::string& field,
                               const std::string& value, const std::string& reason) {
        // "file: field = value: reason"; a flag is its own file ("--step = 0: ...").
        std::string m = file;
        if (!field.empty()) m += ": " + field;
        if (!value.empty()) m += " = " + value;
        m += ": " + reason;
        return m;
    }
    std::string file_, field_, value_;
};

// An operating-system failure (open, read, map, write, rename) on a path.
class IoError : public Error {
public:
    IoError(const std::string& path, const std::string& what) : Error(path + ": " + what) {}
};

template <class T>
std::string toString(const T& v) {
    std::ostringstream s;
    s.precision(17);
    s << v;
    return s.str();
}

}  // namespace boldcast
