// Tests for boldcast::Json: construction, access, dump formatting, the strict parser
// and its error messages.
#include "boldcast/error.h"
#include "boldcast/json.h"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

using boldcast::Error;
using boldcast::Json;
using Catch::Contains;

namespace {

Json sampleValue() {
    Json o = Json::object();
    o.set("name", "scan \"01\"\n\ttab\\");
    o.set("dims", Json::arrayOf(std::vector<int>{64, 64, 36, 200}));
    o.set("tr", 2.5);
    o.set("neg", -3);
    o.set("tiny", 1e-300);
    o.set("huge", 1.7976931348623157e308);
    o.set("third", 1.0 / 3.0);
    o.set("ok", true);
    o.set("bad", false);
    o.set("none", nullptr);
    o.set("utf8", "\xC3\xA9\xE2\x82\xAC\xF0\x9F\x98\x80");  // é € 😀
    o.set("ctrl", std::string("\x01\x1f\x7f\0z", 5));
    o.set("empty_array", Json::array());
    o.set("empty_object", Json::object());
    o.set("empty_string", "");
    Json inner = Json::object();
    inner.set("a", Json::arrayOf(std::vector<double>{0.1, -0.0, 1e21}));
    Json nested = Json::array();
    nested.push(Json::array());
    nested.push(inner);
    nested.push(Json::object());
    o.set("nested", nested);
    return o;
}

std::string nestedArrays(int depth) {
    return std::string(static_cast<size_t>(depth), '[') + std::string(static_cast<size_t>(depth), ']');
}

}  // namespace

TEST_CASE("json: default and typed construction", "[json]") {
    Json n;
    CHECK(n.isNull());
    CHECK(n.type() == Json::Type::Null);
    CHECK(Json(nullptr).isNull());
    CHECK(Json(true).asBool());
    CHECK_FALSE(Json(false).asBool());
    CHECK(Json(42).asInt() == 42);
    CHECK(Json(42L).asInt() == 42);
    CHECK(Json(-42LL).asInt() == -42);
    CHECK(Json(7u).asInt() == 7);
    CHECK(Json(7ul).asInt() == 7);
    CHECK(Json(7ull).asInt() == 7);
    CHECK(Json(2.5).asNumber() == 2.5);
    CHECK(Json("abc").asString() == "abc");
    CHECK(Json(std::string("xyz")).asString() == "xyz");
    CHECK(Json::array().isArray());
    CHECK(Json::array().size() == 0);
    CHECK(Json::object().isObject());
    CHECK(Json::object().size() == 0);
}

TEST_CASE("json: arrays and objects", "[json]") {
    Json a = Json::array();
    a.push(1);
    a.push("two");
    a.push(Json::object());
    REQUIRE(a.size() == 3);
    CHECK(a[0].asInt() == 1);
    CHECK(a[1].asString() == "two");
    CHECK(a[2].isObject());
    CHECK(a.items().size() == 3);

    Json o = Json::object();
    o.set("b", 1);
    o.set("a", 2);
    o.set("c", 3);
    o.set("a", 20);  // replaces in place, keeps order
    REQUIRE(o.size() == 3);
    CHECK(o.members()[0].first == "b");
    CHECK(o.members()[1].first == "a");
    CHECK(o.members()[1].second.asInt() == 20);
    CHECK(o.members()[2].first == "c");
    CHECK(o.has("a"));
    CHECK_FALSE(o.has("z"));
    CHECK(o.find("z") == nullptr);
    REQUIRE(o.find("c") != nullptr);
    CHECK(o.find("c")->asInt() == 3);
    CHECK(o["b"].asInt() == 1);
    CHECK(o.dump() == R"({"b":1,"a":20,"c":3})");

    CHECK(Json::arrayOf(std::vector<std::string>{"x", "y"}).dump() == R"(["x","y"])");
}

TEST_CASE("json: accessor type mismatches name expected and actual type", "[json]") {
    REQUIRE_THROWS_AS(Json(1).asString(), Error);
    REQUIRE_THROWS_WITH(Json(1).asString(), Contains("expected string") && Contains("got number"));
    REQUIRE_THROWS_WITH(Json("x").asNumber(), Contains("expected number") && Contains("got string"));
    REQUIRE_THROWS_WITH(Json("x").asInt(), Contains("expected number") && Contains("got string"));
    REQUIRE_THROWS_WITH(Json().asBool(), Contains("expected bool") && Contains("got null"));
    REQUIRE_THROWS_WITH(Json(true).asNumber(), Contains("expected number") && Contains("got bool"));
    REQUIRE_THROWS_WITH(Json::array().asString(), Contains("got array"));
    REQUIRE_THROWS_WITH(Json::object().asString(), Contains("got object"));
    REQUIRE_THROWS_WITH(Json(1).push(2), Contains("expected array") && Contains("got number"));
    REQUIRE_THROWS_WITH(Json::array().set("k", 1), Contains("expected object") && Contains("got array"));
    REQUIRE_THROWS_WITH(Json(1).items(), Contains("expected array"));
    REQUIRE_THROWS_WITH(Json(1).members(), Contains("expected object"));
    REQUIRE_THROWS_WITH(Json("s").size(), Contains("expected array or object") && Contains("got string"));
}

TEST_CASE("json: indexing errors", "[json]") {
    Json a = Json::arrayOf(std::vector<int>{1, 2, 3});
    REQUIRE_THROWS_WITH(a[3], Contains("index 3") && Contains("size 3"));
    REQUIRE_THROWS_WITH(Json::array()[0], Contains("index 0"));
    REQUIRE_THROWS_WITH(Json::object()[size_t{0}], Contains("expected array") && Contains("got object"));
    REQUIRE_THROWS_WITH(Json(5)[size_t{0}], Contains("expected array") && Contains("got number"));

    Json o = Json::object();
    o.set("present", 1);
    REQUIRE_THROWS_AS(o["absent"], Error);
    REQUIRE_THROWS_WITH(o["absent"], Contains("missing key") && Contains("\"absent\""));
    REQUIRE_THROWS_WITH(a["k"], Contains("expected object") && Contains("got array"));
    REQUIRE_THROWS_WITH(Json()["k"], Contains("expected object") && Contains("got null"));
    REQUIRE_THROWS_WITH(Json().has("k"), Contains("expected object"));
}

TEST_CASE("json: asInt range and integrality", "[json]") {
    CHECK(Json(0).asInt() == 0);
    CHECK(Json(-0.0).asInt() == 0);
    CHECK(Json(3.0).asInt() == 3);
    CHECK(Json(9007199254740991.0).asInt() == 9007199254740991LL);
    CHECK(Json(-9007199254740991.0).asInt() == -9007199254740991LL);
    CHECK(Json::parse("1e3").asInt() == 1000);
    REQUIRE_THROWS_WITH(Json(2.5).asInt(), Contains("integer") && Contains("2.5"));
    REQUIRE_THROWS_WITH(Json(9007199254740992.0).asInt(), Contains("2^53"));
    REQUIRE_THROWS_WITH(Json(1e19).asInt(), Contains("2^53"));
    REQUIRE_THROWS_WITH(Json(-1e300).asInt(), Contains("2^53"));
    REQUIRE_THROWS_AS(Json(std::numeric_limits<double>::quiet_NaN()).asInt(), Error);
    REQUIRE_THROWS_AS(Json(std::numeric_limits<double>::infinity()).asInt(), Error);
}

TEST_CASE("json: equality is deep and ordered", "[json]") {
    CHECK(Json() == Json());
    CHECK(Json(1) == Json(1.0));
    CHECK(Json(1) != Json(2));
    CHECK(Json(1) != Json("1"));
    CHECK(Json(true) != Json(1));
    CHECK(Json() != Json(false));
    CHECK(Json("a") == Json(std::string("a")));
    CHECK(Json::array() != Json::object());
    CHECK(sampleValue() == sampleValue());

    Json x = Json::object();
    x.set("a", 1);
    x.set("b", 2);
    Json y = Json::object();
    y.set("b", 2);
    y.set("a", 1);
    CHECK(x != y);  // member order matters
    Json z = Json::object();
    z.set("a", 1);
    z.set("b", Json::arrayOf(std::vector<int>{1}));
    CHECK(x != z);
    Json w = Json::arrayOf(std::vector<int>{1, 2});
    CHECK(w != Json::arrayOf(std::vector<int>{1, 2, 3}));
    CHECK(w == Json::arrayOf(std::vector<int>{1, 2}));
}

TEST_CASE("json: exact compact and pretty dumps", "[json]") {
    Json o = Json::object();
    o.set("a", 1);
    o.set("b", Json::arrayOf(std::vector<int>{1, 2}));
    CHECK(o.dump() == R"({"a":1,"b":[1,2]})");
    CHECK(o.dump(-1) == R"({"a":1,"b":[1,2]})");
    // Pretty output keeps arrays of scalars on one line.
    CHECK(o.dump(2) == "{\n  \"a\": 1,\n  \"b\": [1, 2]\n}");
    CHECK(o.dump(0) == "{\n\"a\": 1,\n\"b\": [1, 2]\n}");

    Json e = Json::object();
    e.set("arr", Json::array());
    e.set("obj", Json::object());
    e.set("s", "");
    e.set("n", nullptr);
    e.set("t", true);
    e.set("f", false);
    CHECK(e.dump() == R"({"arr":[],"obj":{},"s":"","n":null,"t":true,"f":false})");
    CHECK(e.dump(4) ==
          "{\n    \"arr\": [],\n    \"obj\": {},\n    \"s\": \"\",\n    \"n\": null,\n"
          "    \"t\": true,\n    \"f\": false\n}");

    CHECK(Json().dump() == "null");
    CHECK(Json().dump(2) == "null");
    CHECK(Json::array().dump(2) == "[]");
    CHECK(Json::object().dump(2) == "{}");
    Json deep = Json::array();
    deep.push(Json::array());
    deep.push(Json::arrayOf(std::vector<int>{7}));
    CHECK(deep.dump() == "[[],[7]]");
    CHECK(deep.dump(1) == "[\n [],\n [7]\n]");
}

TEST_CASE("json: number formatting", "[json]") {
    CHECK(Json(0).dump() == "0");
    CHECK(Json(42).dump() == "42");
    CHECK(Json(-3).dump() == "-3");
    CHECK(Json(3.0).dump() == "3");
    CHECK(Json(-3.0).dump() == "-3");
    CHECK(Json(0.1).dump() == "0.1");
    CHECK(Json(-0.5).dump() == "-0.5");
    CHECK(Json(2.5).dump() == "2.5");
    CHECK(Json(1e300).dump() == "1e300");
    CHECK(Json(-1e300).dump() == "-1e300");
    CHECK(Json(1e-7).dump() == "1e-7");
    CHECK(Json(1.5e-10).dump() == "1.5e-10");
    CHECK(Json(-0.0).dump() == "-0");
    CHECK(std::signbit(Json::parse(Json(-0.0).dump()).asNumber()));
    CHECK(Json(9007199254740991.0).dump() == "9007199254740991");
    CHECK(Json(-9007199254740991.0).dump() == "-9007199254740991");
    CHECK(Json(9007199254740992.0).dump() == "9007199254740992");  // 2^53
    CHECK(Json(1e21).dump() == "1e21");
    CHECK(Json(123456789012.0).dump() == "123456789012");
    CHECK(Json(1.0 / 3.0).dump() == "0.3333333333333333");
    CHECK(Json(5e-324).dump() == "5e-324");
    CHECK(Json(1.7976931348623157e308).dump() == "1.7976931348623157e308");
    CHECK(Json(std::numeric_limits<double>::quiet_NaN()).dump() == "null");
    CHECK(Json(std::numeric_limits<double>::infinity()).dump() == "null");
    CHECK(Json(-std::numeric_limits<double>::infinity()).dump() == "null");
    Json a = Json::array();
    a.push(std::numeric_limits<double>::quiet_NaN());
    a.push(1);
    CHECK(a.dump() == "[null,1]");

    // Every printed number parses back to the identical double.
    const double values[] = {0.1, 0.2, 0.3, 1.0 / 3.0, 2.0 / 3.0, 1e-7, 1e300, 1e-300, 5e-324,
                             2.2250738585072014e-308, 1.7976931348623157e308, 9007199254740993.0,
                             18446744073709551616.0, -123.456, 6.02214076e23, 3.14159265358979};
    for (double v : values) {
        INFO(v);
        const Json back = Json::parse(Json(v).dump());
        CHECK(back.asNumber() == v);
    }
}

TEST_CASE("json: parses scalars and numbers", "[json]") {
    CHECK(Json::parse("null").isNull());
    CHECK(Json::parse("true").asBool());
    CHECK_FALSE(Json::parse("false").asBool());
    CHECK(Json::parse("  \t\r\n 42 \n").asInt() == 42);
    CHECK(Json::parse("0").asNumber() == 0.0);
    CHECK(std::signbit(Json::parse("-0").asNumber()));
    CHECK(Json::parse("-0.0").asNumber() == 0.0);
    CHECK(Json::parse("3.25").asNumber() == 3.25);
    CHECK(Json::parse("-12.5e2").asNumber() == -1250.0);
    CHECK(Json::parse("1E+2").asNumber() == 100.0);
    CHECK(Json::parse("1e-2").asNumber() == 0.01);
    CHECK(Json::parse("0.1").asNumber() == 0.1);
    CHECK(Json::parse("1e308").asNumber() == 1e308);
    CHECK(Json::parse("5e-324").asNumber() == 5e-324);
    CHECK(Json::parse("1e-400").asNumber() == 0.0);  // underflow rounds to zero
    CHECK(std::signbit(Json::parse("-1e-400").asNumber()));
    CHECK(Json::parse("0e999999999999").asNumber() == 0.0);
    CHECK(Json::parse("0.000000000000000000000000000000000000000000001e45").asNumber() == 1.0);
    CHECK(Json::parse("\"hi\"").asString() == "hi");
}

TEST_CASE("json: parses nested values", "[json]") {
    const std::string text = R"({
      "name": "bold",
      "dims": [64, 64, 36, 200],
      "pixdim": [2.0, 2.0, 3.5, 2.5],
      "meta": {"task": "rest", "flags": [true, false, null], "empty": {}, "none": []},
      "n": -1.5e-3
    })";
    const Json j = Json::parse(text, "meta.json");
    REQUIRE(j.isObject());
    REQUIRE(j.size() == 5);
    CHECK(j.members()[0].first == "name");
    CHECK(j.members()[4].first == "n");
    CHECK(j["name"].asString() == "bold");
    CHECK(j["dims"].size() == 4);
    CHECK(j["dims"][3].asInt() == 200);
    CHECK(j["pixdim"][2].asNumber() == 3.5);
    CHECK(j["meta"]["task"].asString() == "rest");
    CHECK(j["meta"]["flags"][0].asBool());
    CHECK_FALSE(j["meta"]["flags"][1].asBool());
    CHECK(j["meta"]["flags"][2].isNull());
    CHECK(j["meta"]["empty"].isObject());
    CHECK(j["meta"]["none"].isArray());
    CHECK(j["n"].asNumber() == -1.5e-3);
    CHECK(j.dump() ==
          R"({"name":"bold","dims":[64,64,36,200],"pixdim":[2,2,3.5,2.5],)"
          R"("meta":{"task":"rest","flags":[true,false,null],"empty":{},"none":[]},"n":-0.0015})");
}

TEST_CASE("json: round trips compact and pretty", "[json]") {
    const Json values[] = {Json(), Json(true), Json(false), Json(0), Json(-17), Json(0.1),
                           Json(1e-300), Json("text"), Json(""), Json::array(), Json::object(),
                           sampleValue()};
    for (const Json& v : values) {
        INFO(v.dump());
        CHECK(Json::parse(v.dump()) == v);
        CHECK(Json::parse(v.dump(2)) == v);
        CHECK(Json::parse(v.dump(0)) == v);
        CHECK(Json::parse(v.dump(7)) == v);
        // dump is a fixed point after one round trip
        CHECK(Json::parse(v.dump()).dump() == v.dump());
        CHECK(Json::parse(v.dump(2)).dump(2) == v.dump(2));
    }
}

TEST_CASE("json: string escapes when dumping", "[json]") {
    CHECK(Json("a\"b").dump() == R"("a\"b")");
    CHECK(Json("a\\b").dump() == R"("a\\b")");
    CHECK(Json("\n\t\r\b\f").dump() == R"("\n\t\r\b\f")");
    CHECK(Json(std::string("\x00\x01\x1f", 3)).dump() == R"("\u0000\u0001\u001f")");
    CHECK(Json("/").dump() == R"("/")");
    CHECK(Json("\x7f").dump() == "\"\x7f\"");
    CHECK(Json("\xC3\xA9t\xC3\xA9").dump() == "\"\xC3\xA9t\xC3\xA9\"");  // UTF-8 unchanged
    CHECK(Json("\xF0\x9F\x98\x80").dump() == "\"\xF0\x9F\x98\x80\"");
    Json o = Json::object();
    o.set("k\"ey\n", "v");
    CHECK(o.dump() == R"({"k\"ey\n":"v"})");
}

TEST_CASE("json: string escapes when parsing", "[json]") {
    CHECK(Json::parse(R"("\"\\\/\b\f\n\r\t")").asString() == "\"\\/\b\f\n\r\t");
    CHECK(Json::parse(R"("\u0041\u00e9\u20AC")").asString() == "A\xC3\xA9\xE2\x82\xAC");
    CHECK(Json::parse(R"("\u0000")").asString() == std::string(1, '\0'));
    CHECK(Json::parse(R"("\u007f\u0080\u07ff\u0800\uffff")").asString() ==
          "\x7f\xC2\x80\xDF\xBF\xE0\xA0\x80\xEF\xBF\xBF");
    CHECK(Json::parse(R"("\ud83d\ude00")").asString() == "\xF0\x9F\x98\x80");
    CHECK(Json::parse(R"("\uD83D\uDE00")").asString() == "\xF0\x9F\x98\x80");
    CHECK(Json::parse(R"("\uD800\uDC00")").asString() == "\xF0\x90\x80\x80");   // U+10000
    CHECK(Json::parse(R"("\uDBFF\uDFFF")").asString() == "\xF4\x8F\xBF\xBF");   // U+10FFFF
    CHECK(Json::parse("\"\xC3\xA9\xE2\x82\xAC\xF0\x9F\x98\x80\"").asString() ==
          "\xC3\xA9\xE2\x82\xAC\xF0\x9F\x98\x80");
    CHECK(Json::parse("\"\x7f\"").asString() == "\x7f");
    // Escaped output parses back to the original bytes.
    std::string all;
    for (int c = 1; c < 128; ++c) all += static_cast<char>(c);
    all += "\xC3\xA9";
    CHECK(Json::parse(Json(all).dump()).asString() == all);
}

TEST_CASE("json: string errors", "[json]") {
    REQUIRE_THROWS_AS(Json::parse("\"abc"), Error);
    REQUIRE_THROWS_WITH(Json::parse("[\"abc", "s.json"),
                        Contains("s.json: offset 1 (line 1, column 2)") && Contains("unterminated string"));
    REQUIRE_THROWS_WITH(Json::parse("\"a\nb\""), Contains("offset 2") && Contains("control character"));
    REQUIRE_THROWS_WITH(Json::parse("\"a\tb\""), Contains("offset 2") && Contains("control character"));
    REQUIRE_THROWS_WITH(Json::parse(std::string("\"a\0b\"", 5)), Contains("offset 2") && Contains("control"));
    REQUIRE_THROWS_WITH(Json::parse(R"("ab\x")"), Contains("offset 3") && Contains("invalid escape"));
    REQUIRE_THROWS_WITH(Json::parse(R"("\')"), Contains("offset 1") && Contains("invalid escape"));
    REQUIRE_THROWS_WITH(Json::parse("\"\\"), Contains("offset 1"));
    REQUIRE_THROWS_WITH(Json::parse(R"("\u12")"), Contains("offset 1") && Contains("4 hex digits"));
    REQUIRE_THROWS_WITH(Json::parse(R"("\u12G4")"), Contains("offset 1") && Contains("4 hex digits"));
    REQUIRE_THROWS_WITH(Json::parse(R"("\U0041")"), Contains("invalid escape"));
    REQUIRE_THROWS_WITH(Json::parse(R"("x\ud83d")"), Contains("offset 2") && Contains("lone high surrogate"));
    REQUIRE_THROWS_WITH(Json::parse(R"("\ud83dabc")"), Contains("offset 1") && Contains("lone high surrogate"));
    REQUIRE_THROWS_WITH(Json::parse(R"("\ud83d\n")"), Contains("lone high surrogate"));
    REQUIRE_THROWS_WITH(Json::parse(R"("\ud83d\u0041")"), Contains("offset 7") && Contains("low surrogate"));
    REQUIRE_THROWS_WITH(Json::parse(R"("\ud83d\ud83d")"), Contains("offset 7") && Contains("low surrogate"));
    REQUIRE_THROWS_WITH(Json::parse(R"("\ude00")"), Contains("offset 1") && Contains("lone low surrogate"));
}

TEST_CASE("json: invalid UTF-8 in strings", "[json]") {
    const char* bad[] = {
        "\"\x80\"",              // lone continuation byte
        "\"\xC0\x80\"",          // overlong NUL
        "\"\xC1\xBF\"",          // overlong
        "\"\xE0\x80\x80\"",      // overlong 3-byte
        "\"\xED\xA0\x80\"",      // UTF-16 surrogate encoded in UTF-8
        "\"\xF0\x80\x80\x80\"",  // overlong 4-byte
        "\"\xF4\x90\x80\x80\"",  // above U+10FFFF
        "\"\xF5\x80\x80\x80\"",  // invalid lead
        "\"\xFF\"",              // invalid byte
        "\"\xC3\"",              // truncated before the quote
        "\"\xE2\x82\"",          // truncated 3-byte
        "\"\xC3",                // truncated at end of input
    };
    for (const char* text : bad) {
        INFO(text);
        REQUIRE_THROWS_WITH(Json::parse(text), Contains("offset 1") && Contains("UTF-8"));
    }
    REQUIRE_THROWS_WITH(Json::parse("[\"ok\",\"a\xC3\x28\"]"), Contains("offset 8") && Contains("UTF-8"));
    // Boundary code points that are valid.
    CHECK(Json::parse("\"\xC2\x80\xDF\xBF\xE0\xA0\x80\xED\x9F\xBF\xEE\x80\x80\xF0\x90\x80\x80\xF4\x8F\xBF\xBF\"")
              .asString()
              .size() == 21);
    // Non-ASCII bytes outside strings are rejected too.
    REQUIRE_THROWS_WITH(Json::parse("\xEF\xBB\xBF{}"), Contains("offset 0") && Contains("0xef"));
}

TEST_CASE("json: number errors", "[json]") {
    REQUIRE_THROWS_WITH(Json::parse("01"), Contains("offset 0") && Contains("leading zero"));
    REQUIRE_THROWS_WITH(Json::parse("[-012]"), Contains("offset 2") && Contains("leading zero"));
    REQUIRE_THROWS_WITH(Json::parse("+1"), Contains("offset 0") && Contains("expected a JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("-"), Contains("offset 1") && Contains("digit after '-'"));
    REQUIRE_THROWS_WITH(Json::parse("-a"), Contains("offset 1") && Contains("digit after '-'"));
    REQUIRE_THROWS_WITH(Json::parse("1."), Contains("offset 2") && Contains("digit after decimal point"));
    REQUIRE_THROWS_WITH(Json::parse(".5"), Contains("offset 0") && Contains("expected a JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("1.e5"), Contains("offset 2") && Contains("digit after decimal point"));
    REQUIRE_THROWS_WITH(Json::parse("1e"), Contains("offset 2") && Contains("digit in exponent"));
    REQUIRE_THROWS_WITH(Json::parse("1e+"), Contains("offset 3") && Contains("digit in exponent"));
    REQUIRE_THROWS_WITH(Json::parse("NaN"), Contains("offset 0") && Contains("expected a JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("Infinity"), Contains("offset 0") && Contains("expected a JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("-Infinity"), Contains("offset 1") && Contains("digit after '-'"));
    REQUIRE_THROWS_WITH(Json::parse("0x10"), Contains("offset 1") && Contains("after the JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("[0x10]"), Contains("offset 2") && Contains("expected ',' or ']'"));
    REQUIRE_THROWS_WITH(Json::parse("1e400"), Contains("offset 0") && Contains("out of range"));
    REQUIRE_THROWS_WITH(Json::parse("[1, -1e309]"), Contains("offset 4") && Contains("out of range"));
    REQUIRE_THROWS_WITH(Json::parse(std::string(400, '9')), Contains("offset 0") && Contains("out of range"));
    REQUIRE_THROWS_WITH(Json::parse("1e5e"), Contains("offset 3") && Contains("after the JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("1" + std::string(400, '0') + "e-50"), Contains("out of range"));
    CHECK(Json::parse("1" + std::string(400, '0') + "e-390").asNumber() == 1e10);
}

TEST_CASE("json: literal and structure errors report offset, line and column", "[json]") {
    REQUIRE_THROWS_WITH(Json::parse("{\n  \"key\" 1}", "meta.json"),
                        Contains("meta.json: offset 10 (line 2, column 9): expected ':' after object key"));
    REQUIRE_THROWS_WITH(Json::parse("", "empty.json"),
                        Contains("empty.json: offset 0 (line 1, column 1)") && Contains("expected a JSON value") &&
                            Contains("end of input"));
    REQUIRE_THROWS_WITH(Json::parse("   \n "), Contains("offset 5 (line 2, column 2)"));
    REQUIRE_THROWS_WITH(Json::parse("tru"), Contains("offset 0") && Contains("'true'"));
    REQUIRE_THROWS_WITH(Json::parse("[truE]"), Contains("offset 1") && Contains("'true'"));
    REQUIRE_THROWS_WITH(Json::parse("nul"), Contains("'null'"));
    REQUIRE_THROWS_WITH(Json::parse("fals"), Contains("'false'"));
    REQUIRE_THROWS_WITH(Json::parse("None"), Contains("offset 0") && Contains("expected a JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("[1,]"), Contains("offset 3") && Contains("trailing comma"));
    REQUIRE_THROWS_WITH(Json::parse("{\"a\":1,}"), Contains("offset 7") && Contains("trailing comma"));
    REQUIRE_THROWS_WITH(Json::parse("[1 2]"), Contains("offset 3") && Contains("expected ',' or ']' after array element"));
    REQUIRE_THROWS_WITH(Json::parse("[1"), Contains("offset 2") && Contains("end of input"));
    REQUIRE_THROWS_WITH(Json::parse("["), Contains("offset 1") && Contains("expected a JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("[,1]"), Contains("offset 1") && Contains("expected a JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("{"), Contains("offset 1") && Contains("expected string object key"));
    REQUIRE_THROWS_WITH(Json::parse("{a:1}"), Contains("offset 1") && Contains("expected string object key"));
    REQUIRE_THROWS_WITH(Json::parse("{'a':1}"), Contains("offset 1") && Contains("string object key"));
    REQUIRE_THROWS_WITH(Json::parse("{1:1}"), Contains("offset 1") && Contains("string object key"));
    REQUIRE_THROWS_WITH(Json::parse("{\"a\"}"), Contains("offset 4") && Contains("expected ':'"));
    REQUIRE_THROWS_WITH(Json::parse("{\"a\":}"), Contains("offset 5") && Contains("expected a JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("{\"a\":1 \"b\":2}"), Contains("offset 7") &&
                                                               Contains("expected ',' or '}' after object member"));
    REQUIRE_THROWS_WITH(Json::parse("{\"a\":1"), Contains("offset 6") && Contains("end of input"));
    REQUIRE_THROWS_WITH(Json::parse("]"), Contains("offset 0"));
    REQUIRE_THROWS_WITH(Json::parse("// c\n1"), Contains("offset 0"));
    REQUIRE_THROWS_WITH(Json::parse("[1]/*c*/"), Contains("offset 3") && Contains("after the JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("\f1"), Contains("offset 0") && Contains("0x0c"));  // \f is not JSON whitespace
}

TEST_CASE("json: trailing characters after the value", "[json]") {
    CHECK(Json::parse("{}  \n\t\r ").isObject());
    REQUIRE_THROWS_WITH(Json::parse("{} x", "t.json"),
                        Contains("t.json: offset 3 (line 1, column 4)") && Contains("after the JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("1 2"), Contains("offset 2") && Contains("after the JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("nulls"), Contains("offset 4") && Contains("after the JSON value"));
    REQUIRE_THROWS_WITH(Json::parse("[]]"), Contains("offset 2"));
    REQUIRE_THROWS_WITH(Json::parse(std::string("1\0", 2)), Contains("offset 1") && Contains("0x00"));
    REQUIRE_THROWS_WITH(Json::parse("\"a\"\n\n  \"b\""), Contains("offset 7 (line 3, column 3)"));
}

TEST_CASE("json: duplicate object keys name the key", "[json]") {
    REQUIRE_THROWS_WITH(Json::parse("{\"a\":1,\"a\":2}", "dup.json"),
                        Contains("dup.json: offset 7") && Contains("duplicate object key \"a\""));
    REQUIRE_THROWS_WITH(Json::parse(R"({"x":{"k":1,"j":2,"k":3}})"),
                        Contains("offset 18") && Contains("duplicate object key \"k\""));
    // Escapes are decoded before comparing keys.
    REQUIRE_THROWS_WITH(Json::parse(R"({"ab":1,"a\u0062":2})"), Contains("duplicate object key \"ab\""));
    // Same key in different objects is fine.
    CHECK(Json::parse(R"([{"a":1},{"a":2}])").size() == 2);

    // Large object: duplicates are found beyond the small-object fast path too.
    for (int dupAt : {1, 15, 16, 17, 999}) {
        INFO(dupAt);
        std::string text = "{";
        for (int i = 0; i < 1000; ++i) text += "\"k" + std::to_string(i) + "\":" + std::to_string(i) + ",";
        const size_t keyOffset = text.size();
        text += "\"k" + std::to_string(dupAt) + "\":0}";
        REQUIRE_THROWS_WITH(Json::parse(text), Contains("offset " + std::to_string(keyOffset)) &&
                                                   Contains("duplicate object key \"k" + std::to_string(dupAt) + "\""));
    }
}

TEST_CASE("json: depth limit", "[json]") {
    const Json ok = Json::parse(nestedArrays(256));
    const Json* p = &ok;
    int depth = 0;
    while (p->isArray() && p->size() == 1) {
        p = &(*p)[0];
        ++depth;
    }
    CHECK(depth == 255);
    CHECK(p->isArray());
    CHECK(ok.dump() == nestedArrays(256));
    REQUIRE_THROWS_WITH(Json::parse(nestedArrays(257), "deep.json"),
                        Contains("deep.json: offset 256") && Contains("nesting depth") && Contains("256"));

    std::string objects;
    for (int i = 0; i < 256; ++i) objects += "{\"a\":";
    objects += "1";
    for (int i = 0; i < 256; ++i) objects += "}";
    CHECK(Json::parse(objects).isObject());
    const std::string tooDeep = "[" + objects + "]";
    REQUIRE_THROWS_WITH(Json::parse(tooDeep), Contains("nesting depth"));

    // Far deeper input fails cleanly instead of overflowing the stack.
    REQUIRE_THROWS_WITH(Json::parse(std::string(1000000, '[')), Contains("offset 256") && Contains("nesting depth"));
    REQUIRE_THROWS_WITH(Json::parse(std::string(100000, '{')), Contains("string object key"));
    std::string mixed;
    for (int i = 0; i < 100000; ++i) mixed += "{\"a\":[";
    REQUIRE_THROWS_WITH(Json::parse(mixed), Contains("nesting depth"));
}

TEST_CASE("json: large inputs", "[json]") {
    // A large array of numbers.
    Json big = Json::array();
    for (int i = 0; i < 200000; ++i) big.push(i % 3 == 0 ? Json(i) : Json(i * 0.001 - 7.5));
    const std::string text = big.dump();
    const Json back = Json::parse(text);
    REQUIRE(back.size() == 200000);
    CHECK(back == big);
    CHECK(back[199999].asNumber() == big[199999].asNumber());

    // A large object (duplicate detection must stay fast).
    std::string obj = "{";
    for (int i = 0; i < 100000; ++i) {
        if (i) obj += ',';
        obj += "\"key" + std::to_string(i) + "\":" + std::to_string(i);
    }
    obj += "}";
    const Json o = Json::parse(obj);
    REQUIRE(o.size() == 100000);
    CHECK(o.members()[54321].first == "key54321");
    CHECK(o.members()[54321].second.asInt() == 54321);
    CHECK(Json::parse(o.dump(2)) == o);

    // A long string with escapes and UTF-8.
    std::string s;
    for (int i = 0; i < 100000; ++i) s += "ab\"\\\n\xC3\xA9\xF0\x9F\x98\x80";
    const Json js(s);
    CHECK(Json::parse(js.dump()).asString() == s);

    // Error offsets are exact deep into a large input.
    std::string broken = text;
    broken.back() = ',';
    REQUIRE_THROWS_WITH(Json::parse(broken), Contains("offset " + std::to_string(text.size())) &&
                                                 Contains("end of input"));
}
