// Json::parse names the first byte of a token that may not stand where it is,
// before any fault inside that token, and reports leading zeros, surrogates and
// UTF-8 at the byte where the bad sequence starts: the messages the hand-written
// parser gave, kept now that nlohmann's lexer reads the text (it reads a whole
// token before its parser looks at where the token is).
#include "boldcast/error.h"
#include "boldcast/json.h"

#include <catch2/catch.hpp>

#include <string>

using boldcast::Error;
using boldcast::Json;

namespace {

std::string parseError(const std::string& text) {
    try {
        Json::parse(text, "t.json");
    } catch (const Error& e) {
        return e.what();
    }
    return "parsed";
}

}  // namespace

TEST_CASE("json errors: a faulty token where none may stand is named by its first byte", "[json]") {
    CHECK(parseError("[1 -,2]") == "t.json: offset 3 (line 1, column 4): expected ',' or ']' after array element, got '-'");
    CHECK(parseError("{\"a\":1 -x}") ==
          "t.json: offset 7 (line 1, column 8): expected ',' or '}' after object member, got '-'");
    CHECK(parseError("{\"a\" -}") == "t.json: offset 5 (line 1, column 6): expected ':' after object key, got '-'");
    CHECK(parseError("[1 \"abc") ==
          "t.json: offset 3 (line 1, column 4): expected ',' or ']' after array element, got '\"'");
    CHECK(parseError("{\"a\":1 \"b\\x\"}") ==
          "t.json: offset 7 (line 1, column 8): expected ',' or '}' after object member, got '\"'");
    CHECK(parseError("1 tru") == "t.json: offset 2 (line 1, column 3): unexpected 't' after the JSON value");
    CHECK(parseError("[1 nul]") == "t.json: offset 3 (line 1, column 4): expected ',' or ']' after array element, got 'n'");
    CHECK(parseError("{tru:1}") == "t.json: offset 1 (line 1, column 2): expected string object key, got 't'");
    CHECK(parseError("[1 \\u]") == "t.json: offset 3 (line 1, column 4): expected ',' or ']' after array element, got '\\'");
    CHECK(parseError("[1 \xC3\x28]") ==
          "t.json: offset 3 (line 1, column 4): expected ',' or ']' after array element, got byte 0xc3");
    CHECK(parseError("\"a\" \"\xFF\"") == "t.json: offset 4 (line 1, column 5): unexpected '\"' after the JSON value");
    CHECK(parseError(" [true false]") ==
          "t.json: offset 7 (line 1, column 8): expected ',' or ']' after array element, got 'f'");
}

TEST_CASE("json errors: adjacent numbers, leading zeros and faults in keys", "[json]") {
    CHECK(parseError("0-1") == "t.json: offset 1 (line 1, column 2): unexpected '-' after the JSON value");
    CHECK(parseError("[0.5.3]") == "t.json: offset 4 (line 1, column 5): expected ',' or ']' after array element, got '.'");
    CHECK(parseError("[1e5-3]") == "t.json: offset 4 (line 1, column 5): expected ',' or ']' after array element, got '-'");
    CHECK(parseError("[-08.5e-u]") == "t.json: offset 2 (line 1, column 3): leading zeros are not allowed in numbers");
    CHECK(parseError("01.") == "t.json: offset 0 (line 1, column 1): leading zeros are not allowed in numbers");
    CHECK(parseError("{\"a\\u12\":1}") ==
          "t.json: offset 3 (line 1, column 4): invalid \\u escape: expected 4 hex digits, got '\"'");
    CHECK(parseError("{\"k\":1,\"k\\u00\"}") ==
          "t.json: offset 9 (line 1, column 10): invalid \\u escape: expected 4 hex digits, got '\"'");
    CHECK(parseError("{\"a\":1,\"a\":2,\"b\":3, \"a\":4}") ==
          "t.json: offset 7 (line 1, column 8): duplicate object key \"a\"");
    CHECK(parseError("[\"\xC3\xA9\x80\"]") ==
          "t.json: offset 4 (line 1, column 5): invalid UTF-8 in string: byte 0x80 cannot start a UTF-8 sequence");
    CHECK(parseError("[\"\xE2\x82\"]") ==
          "t.json: offset 2 (line 1, column 3): invalid UTF-8 in string: bad continuation '\"' in the sequence "
          "starting with byte 0xe2");
    CHECK(parseError("[\"\\ud83d\\\"]") ==
          "t.json: offset 2 (line 1, column 3): invalid \\u escape: lone high surrogate \\ud83d (expected a following "
          "low surrogate \\uDC00-\\uDFFF)");
}
