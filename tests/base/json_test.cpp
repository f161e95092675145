#include "base/json.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

namespace rapid::base {
namespace {

using ::testing::HasSubstr;

/// The message a document or a check on it throws.
template <typename F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

std::string parseError(std::string_view text) {
  return errorOf([&] { const JsonDocument doc(text, "t.json"); });
}

// Each test places the offending value by hand; the expected line:column is read off the text.
constexpr std::string_view kRig = R"({
  "schema": "rapid-rig",
  "jb_kgm2": -3.3e-5,
  "nested": {"list": [1, 2, "three"], "flag": true},
  "name": "été",  "after": 5
})";

TEST(JsonDocument, TypeAndRangeErrorsNameTheValuesLineAndColumn) {
  const JsonDocument doc(kRig, "rig.json");
  const JsonValue root = doc.root().object();
  EXPECT_EQ(errorOf([&] { (void)root.at("jb_kgm2").number(Range::nonNegative()); }),
            "rig.json:3:14: /jb_kgm2: expected a finite number >= 0, got -3.3e-05");
  EXPECT_EQ(errorOf([&] { (void)root.at("schema").number(); }),
            "rig.json:2:13: /schema: expected a finite number, got \"rapid-rig\"");
  const JsonValue list = root.at("nested").at("list");
  EXPECT_EQ(errorOf([&] { (void)list.elements()[2].number(); }),
            "rig.json:4:29: /nested/list/2: expected a finite number, got \"three\"");
  EXPECT_EQ(errorOf([&] { (void)root.at("nested").at("flag").string(); }),
            "rig.json:4:47: /nested/flag: expected a string, got true");
  EXPECT_EQ(errorOf([&] { (void)root.at("nested").number(); }),
            "rig.json:4:13: /nested: expected a finite number, got "
            "{\"flag\":true,\"list\":[1,2,\"three\"]}");
  // Columns count characters: "été" is 3 characters, 5 bytes.
  EXPECT_EQ(errorOf([&] { (void)root.at("after").string(); }),
            "rig.json:5:28: /after: expected a string, got 5");
}

TEST(JsonDocument, MissingKeyIsReportedAtItsObject) {
  const JsonDocument doc(kRig, "rig.json");
  EXPECT_EQ(errorOf([&] { (void)doc.root().at("jnut_kgm2", "a finite number >= 0"); }),
            "rig.json:1:1: /jnut_kgm2: expected a finite number >= 0, got nothing (missing)");
  EXPECT_EQ(errorOf([&] { (void)doc.root().at("nested").at("depth"); }),
            "rig.json:4:13: /nested/depth: expected a value, got nothing (missing)");
}

TEST(JsonDocument, UnknownKeysAreRefusedWhereTheyStand) {
  const JsonDocument doc(kRig, "rig.json");
  EXPECT_EQ(errorOf([&] { doc.root().at("nested").onlyKeys({"list"}); }),
            "rig.json:4:47: /nested/flag: expected a key among \"list\", got unknown key \"flag\"");
  EXPECT_NO_THROW(doc.root().at("nested").onlyKeys({"list", "flag"}));
  const JsonDocument commented(R"({"_note": "free text", "a": 1})", "c.json");
  EXPECT_NO_THROW(commented.root().onlyKeys({"a"}, UnderscoreKeys::kComments));
  EXPECT_THAT(errorOf([&] { commented.root().onlyKeys({"a"}); }), HasSubstr("/_note"));
}

TEST(JsonDocument, SyntaxErrorsSayWhatTheGrammarExpected) {
  EXPECT_EQ(parseError("{\n  \"a\": 1,\n  \"b\": 2,\n}"),
            "t.json:4:1: /: expected a key string, got \"}\"");
  EXPECT_EQ(parseError("{\"a\": 1 \"b\": 2}"),
            "t.json:1:9: /: expected ',' or '}', got \"\\\"b\\\"\"");
  EXPECT_EQ(parseError("{\"a\" 1}"), "t.json:1:6: /a: expected ':', got \"1\"");
  EXPECT_EQ(parseError("{\"a\": [1, 2,]}"), "t.json:1:13: /a: expected a JSON value, got \"]\"");
  EXPECT_EQ(parseError("[1 2]"), "t.json:1:4: /: expected ',' or ']', got \"2\"");
  EXPECT_EQ(parseError(""), "t.json:1:1: /: expected a JSON value, got end of input");
  EXPECT_EQ(parseError("{\"a\": {\"b\": \n"),
            "t.json:2:1: /a/b: expected a JSON value, got end of input");
  EXPECT_EQ(parseError("{} x"),
            "t.json:1:4: /: expected the end of the input, got \"x\" (invalid literal)");
  EXPECT_EQ(parseError("{} {}"), "t.json:1:4: /: expected the end of the input, got \"{\"");
}

TEST(JsonDocument, LexerErrorsPointAtTheOffendingCharacterAndExplain) {
  EXPECT_EQ(parseError("{\n  \"a\": 1,\n  oops\n}"),
            "t.json:3:3: /: expected a key string, got \"oops\" (invalid literal)");
  EXPECT_EQ(parseError("{\"a\": tru}"),
            "t.json:1:10: /a: expected a JSON value, got \"tru}\" (invalid literal)");
  EXPECT_THAT(
      parseError("{\"a\": \"x\\q\"}"),
      HasSubstr("t.json:1:10: /a: expected a JSON value, got \"\\\"x\\\\q\\\"\" (invalid string: "
                "forbidden character after backslash)"));
  EXPECT_THAT(parseError("{\"a\": -}"),
              HasSubstr("t.json:1:8: /a: expected a JSON value, got \"-}\" "
                        "(invalid number; expected digit after '-')"));
  EXPECT_THAT(parseError("{\"a\": \"open"),
              HasSubstr("t.json:1:12: /a: expected a JSON value, got \"\\\"open\" (invalid string: "
                        "missing closing quote)"));
}

TEST(JsonDocument, DuplicateKeysAreRefused) {
  EXPECT_EQ(parseError("{\n \"k\": 1,\n \"k\": 2}"),
            "t.json:3:2: /k: expected each key once (first at line 2), got a second \"k\"");
}

TEST(JsonDocument, DeepNestingIsRefusedBeforeItCanHurt) {
  const std::string deep =
      std::string(kMaxJsonDepth + 1, '[') + std::string(kMaxJsonDepth + 1, ']');
  EXPECT_THAT(parseError(deep), HasSubstr("t.json:1:65: "));
  EXPECT_THAT(parseError(deep), HasSubstr("expected at most 64 nested levels, got a deeper array"));
  const std::string ok = std::string(kMaxJsonDepth, '[') + std::string(kMaxJsonDepth, ']');
  EXPECT_NO_THROW(const JsonDocument doc(ok, "t.json"));
}

TEST(JsonDocument, ValuesReadBackAsParsed) {
  const JsonDocument doc(R"({"n": 2500, "f": 2500.0, "u": 18446744073709551615, "s": "x/y~z",
                            "e": "ground", "b": false, "neg": -7, "nul": null})",
                         "t.json");
  const JsonValue r = doc.root();
  EXPECT_EQ(r.at("n").integer(Range::positive()), 2500);
  EXPECT_EQ(r.at("f").integer(Range::positive()), 2500);
  EXPECT_EQ(r.at("neg").integer(Range::finite()), -7);
  EXPECT_THAT(errorOf([&] { (void)r.at("u").integer(Range::finite()); }),
              HasSubstr("/u: expected an integer, got 18446744073709551615"));
  EXPECT_THAT(errorOf([&] { (void)r.at("neg").integer(Range::nonNegative()); }),
              HasSubstr("/neg: expected an integer >= 0, got -7"));
  EXPECT_EQ(r.at("e").oneOf({"common", "ground"}), 1U);
  EXPECT_THAT(errorOf([&] {
                (void)r.at("s").oneOf({"common", "ground"});
              }),
              HasSubstr("/s: expected one of \"common\", \"ground\", got \"x/y~z\""));
  EXPECT_FALSE(r.at("b").boolean());
  EXPECT_TRUE(r.at("nul").isNull());
  EXPECT_FALSE(r.find("absent").has_value());
  EXPECT_EQ(r.at("s").string(), "x/y~z");
  EXPECT_NO_THROW(r.at("e").expectString("ground"));
  EXPECT_THAT(errorOf([&] { r.at("e").expectString("diff"); }),
              HasSubstr("/e: expected \"diff\", got \"ground\""));
  EXPECT_EQ(r.members().size(), 8U);
}

TEST(JsonDocument, PointersEscapeSlashAndTilde) {
  const JsonDocument doc("{\"a/b\": {\"c~d\": \"x\"}}", "t.json");
  EXPECT_EQ(doc.root().at("a/b").at("c~d").pointer(), "/a~1b/c~0d");
  EXPECT_EQ(errorOf([&] { (void)doc.root().at("a/b").at("c~d").number(); }),
            "t.json:1:17: /a~1b/c~0d: expected a finite number, got \"x\"");
}

TEST(JsonDocument, LongValuesAreCutAtTheAgreedLength) {
  const std::string text = "{\"s\": \"" + std::string(100, 'x') + "\"}";
  const JsonDocument doc(text, "t.json");
  EXPECT_THAT(errorOf([&] { (void)doc.root().at("s").number(); }),
              HasSubstr("got \"" + std::string(kQuoteMaxBytes, 'x') + "\"..."));
}

}  // namespace
}  // namespace rapid::base
