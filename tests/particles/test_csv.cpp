#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "spatia/particles/csv.hpp"

namespace spatia::particles {
namespace {

Circles parse_ok(const std::string& text) {
  auto r = parse_circles_csv(text, "t.csv");
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
  return r.ok() ? *r : Circles{};
}

std::string parse_err(const std::string& text) {
  auto r = parse_circles_csv(text, "t.csv");
  EXPECT_FALSE(r.ok()) << "accepted: " << text;
  if (r.ok()) return "";
  EXPECT_EQ(r.error().code, ErrorCode::invalid_input);
  return r.error().message;
}

MATCHER_P(Has, part, "") { return arg.find(part) != std::string::npos; }

// ---- bad input: each error names the file, the line and what is wrong ----
TEST(Csv, empty_input_is_an_error) {
  EXPECT_THAT(parse_err(""), Has("t.csv: empty file"));
  EXPECT_THAT(parse_err("\n\n  \n"), Has("no header"));
}

TEST(Csv, header_must_name_x_y_and_r) {
  EXPECT_THAT(parse_err("x,y\n1,2\n"), Has("t.csv:1: header 'x,y' lacks column(s) r"));
  EXPECT_THAT(parse_err("1,2,3\n"), Has("lacks column(s) x y r"));
  EXPECT_THAT(parse_err("x,y,r,x\n"), Has("names column 'x' twice"));
}

TEST(Csv, rows_must_match_the_header) {
  EXPECT_THAT(parse_err("x,y,r\n1,2,3\n1,2\n"), Has("t.csv:3: 2 fields, but the header has 3"));
  EXPECT_THAT(parse_err("x,y,r\n1,2,3,4\n"), Has("t.csv:2: 4 fields"));
}

TEST(Csv, numbers_are_checked) {
  EXPECT_THAT(parse_err("x,y,r\n1,abc,3\n"), Has("t.csv:2: column 'y': 'abc' is not a number"));
  EXPECT_THAT(parse_err("x,y,r\n1,2,3x\n"), Has("column 'r': '3x' is not a number"));
  EXPECT_THAT(parse_err("x,y,r\n,2,3\n"), Has("column 'x' is empty"));
  EXPECT_THAT(parse_err("x,y,r\nnan,2,3\n"), Has("column 'x': 'nan' is not finite"));
  EXPECT_THAT(parse_err("x,y,r\n1,inf,3\n"), Has("column 'y': 'inf' is not finite"));
  EXPECT_THAT(parse_err("x,y,r\n1,2,1e999\n"), Has("out of double range"));
  EXPECT_THAT(parse_err("x,y,r\n0,0,1\n1,2,0\n"), Has("t.csv:3: column 'r': radius 0 must be > 0"));
  EXPECT_THAT(parse_err("x,y,r\n1,2,-1\n"), Has("radius -1 must be > 0"));
  EXPECT_THAT(parse_err(std::string("x,y,r\n1,2\0,3\n", 13)), Has("NUL byte"));
}

TEST(Csv, messages_escape_binary_garbage) {
  const std::string msg = parse_err("x,y,r\n1,\x01\xff,3\n");
  EXPECT_THAT(msg, Has("\\x01\\xff"));
}

// ---- accepted forms ----
TEST(Csv, reads_rows_in_order) {
  const Circles c = parse_ok("x,y,r\n0.5,-1,0.25\n2,3e-2,1\n");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.x[0], 0.5);
  EXPECT_EQ(c.y[0], -1.0);
  EXPECT_EQ(c.r[0], 0.25);
  EXPECT_EQ(c.y[1], 0.03);
}

TEST(Csv, accepts_crlf_spaces_bom_column_order_extra_columns_and_no_final_newline) {
  const Circles c = parse_ok("\xEF\xBB\xBFid, r ,y,x\r\n7, 1 , 2 ,+3\r\n\r\n8,4,5,6");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.x[0], 3.0);
  EXPECT_EQ(c.y[0], 2.0);
  EXPECT_EQ(c.r[0], 1.0);
  EXPECT_EQ(c.x[1], 6.0);
}

TEST(Csv, accepts_quoted_fields_as_r_and_spreadsheets_write_them) {
  // R's write.csv: quoted names, a quoted row-name column with an empty name.
  const Circles c = parse_ok("\"\",\"x\",\"y\",\"r\"\n\"1\",0.5,-1,0.25\n\"2\", \"2\" ,3,1\n");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.x[0], 0.5);
  EXPECT_EQ(c.r[0], 0.25);
  EXPECT_EQ(c.x[1], 2.0);
  // A delimiter and a doubled quote inside a quoted text column.
  const Circles d = parse_ok("name,x,y,r\n\"a, \"\"b\"\"\",1,2,3\n");
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d.x[0], 1.0);
  EXPECT_EQ(d.r[0], 3.0);
}

TEST(Csv, accepts_tabs_semicolons_and_capital_names) {
  for (const char* text : {"x\ty\tr\n1\t2\t3\n", "x;y;r\n1;2;3\n", "X,Y,R\n1,2,3\n"}) {
    const Circles c = parse_ok(text);
    ASSERT_EQ(c.size(), 1u) << text;
    EXPECT_EQ(c.x[0], 1.0) << text;
    EXPECT_EQ(c.y[0], 2.0) << text;
    EXPECT_EQ(c.r[0], 3.0) << text;
  }
}

TEST(Csv, quotes_and_dialects_are_checked) {
  EXPECT_THAT(parse_err("x,y,r\n\"1,2,3\n"), Has("t.csv:2: field 1: a quoted field has no closing quote"));
  EXPECT_THAT(parse_err("x,y,r\n1,\"2\"2,3\n"), Has("t.csv:2: field 2: text after a quoted field"));
  EXPECT_THAT(parse_err("x,y,r\n1,\"\",3\n"), Has("column 'y' is empty"));
  EXPECT_THAT(parse_err("x;y;r\n0,5;1;1\n"), Has("'0,5' is not a number (a decimal comma?"));
  EXPECT_THAT(parse_err("x,X,y,r\n"), Has("names column 'X' twice"));
  EXPECT_THAT(parse_err("x;y;r\n1,2,3\n"), Has("t.csv:2: 1 fields, but the header has 3"));
}

TEST(Csv, velocities_are_read_where_the_header_names_both) {
  auto r = parse_particles_csv("x,y,r,VX,vy\n1,2,3,0.5,-0.25\n4,5,6,0,1e-3\n", "t.csv");
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->circles.size(), 2u);
  ASSERT_EQ(r->vx.size(), 2u);
  EXPECT_EQ(r->vx[0], 0.5);
  EXPECT_EQ(r->vy[0], -0.25);
  EXPECT_EQ(r->vy[1], 1e-3);
  auto still = parse_particles_csv("x,y,r\n1,2,3\n", "t.csv");
  ASSERT_TRUE(still.ok());
  EXPECT_TRUE(still->vx.empty());
  EXPECT_EQ(still->circles.size(), 1u);
  auto half = parse_particles_csv("x,y,r,vy\n1,2,3,4\n", "t.csv");
  ASSERT_FALSE(half.ok());
  EXPECT_THAT(half.error().message, Has("t.csv:1: header 'x,y,r,vy' names vy but not vx"));
  auto bad = parse_particles_csv("x,y,r,vx,vy\n1,2,3,nan,0\n", "t.csv");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.error().message, Has("t.csv:2: column 'vx': 'nan' is not finite"));
  // The pair query reads circles only: a lone vx is just another column there.
  EXPECT_EQ(parse_ok("x,y,r,vx\n1,2,3,4\n").size(), 1u);
}

TEST(Csv, header_only_is_zero_circles) { EXPECT_EQ(parse_ok("x,y,r\n").size(), 0u); }

TEST(Csv, missing_file_is_invalid_input_naming_the_path) {
  auto r = read_circles_csv("/nonexistent/dir/p.csv");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::invalid_input);
  EXPECT_THAT(r.error().message, Has("/nonexistent/dir/p.csv"));
  auto d = read_circles_csv("/tmp");
  ASSERT_FALSE(d.ok());
  EXPECT_THAT(d.error().message, Has("is a directory"));
}

}  // namespace
}  // namespace spatia::particles
