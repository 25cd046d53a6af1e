// The ULog parser (chamber/ulog.h) on files built byte by byte here from the published format,
// for the parts the simulator's writer and the real logs do not exercise: nested formats and
// arrays, trailing padding left out of a data message, an unsubscription and a new subscription
// of the same topic instance, logged and tagged strings, parameter changes in the data section,
// dropouts, unknown message types, and appended data (incompat flag bit 0) including a message
// cut by an appended-data offset.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "chamber/input_error.h"
#include "chamber/ulog.h"

namespace thermocal::chamber::ulog {
namespace {

template <class T>
void Put(std::string* s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // x86-64 and every ULog writer: little endian
  s->append(b, sizeof(T));
}

// One message: uint16 size of the body, uint8 type, the body.
void Msg(std::string* s, char type, const std::string& body) {
  Put<std::uint16_t>(s, static_cast<std::uint16_t>(body.size()));
  s->push_back(type);
  *s += body;
}

std::string Header() {
  std::string s("ULog\x01\x12\x35", 7);
  s.push_back(1);
  Put<std::uint64_t>(&s, 1000);
  return s;
}

std::string FlagBits(std::uint8_t incompat0, std::vector<std::uint64_t> appended) {
  std::string b(16, '\0');
  b[8] = static_cast<char>(incompat0);
  appended.resize(3, 0);
  for (std::uint64_t a : appended) Put<std::uint64_t>(&b, a);
  return b;
}

std::string Subscribe(std::uint8_t multi_id, std::uint16_t msg_id, const std::string& name) {
  std::string b;
  b.push_back(static_cast<char>(multi_id));
  Put<std::uint16_t>(&b, msg_id);
  return b + name;
}

// A 'D' of "thing": timestamp, v (a nested vec3 of floats), arr (uint8_t[2]), 3 padding bytes
// (left out when `pad` is false, as PX4's logger does).
std::string Thing(std::uint16_t msg_id, std::uint64_t t, float x, float y, float z, std::uint8_t a0,
                  std::uint8_t a1, bool pad) {
  std::string b;
  Put<std::uint16_t>(&b, msg_id);
  Put<std::uint64_t>(&b, t);
  Put<float>(&b, x);
  Put<float>(&b, y);
  Put<float>(&b, z);
  b.push_back(static_cast<char>(a0));
  b.push_back(static_cast<char>(a1));
  if (pad) b += std::string(3, '\0');
  return b;
}

std::string Param(const std::string& type_and_name, std::int32_t v) {
  std::string b;
  b.push_back(static_cast<char>(type_and_name.size()));
  b += type_and_name;
  Put<std::int32_t>(&b, v);
  return b;
}

struct Visit {
  std::uint16_t msg_id;
  std::uint8_t multi_id;
  double t, y, arr1;
};

// Parses `bytes` twice, as the flight-log reader does: once for the formats, then with a visitor
// reading timestamp, the nested v.y and arr[1] of every data message.
std::vector<Visit> Collect(const std::string& bytes, File* out) {
  *out = Parse(bytes, "test.ulg", {});
  const Format& thing = out->formats.at("thing");
  const auto t = FindField(*out, thing, "timestamp");
  const auto y = FindField(*out, thing, "v.y");
  const auto a1 = FindField(*out, thing, "arr[1]");
  EXPECT_TRUE(t && y && a1);
  std::vector<Visit> v;
  if (!(t && y && a1)) return v;
  (void)Parse(bytes, "test.ulg", [&](const Subscription& s, std::span<const std::uint8_t> d) {
    v.push_back({s.msg_id, s.multi_id, t->Read(d), y->Read(d), a1->Read(d)});
  });
  return v;
}

// The definitions every test below starts with.
std::string Definitions(std::string* s) {
  Msg(s, 'F', "vec3:float x;float y;float z;");
  Msg(s, 'F', "thing:uint64_t timestamp;vec3 v;uint8_t[2] arr;uint8_t[3] _padding0;");
  Msg(s, 'P', Param("int32_t TC_G_ENABLE", 0));
  return *s;
}

TEST(ULogFormat, NestedFormatsPaddingResubscriptionStringsAndUnknownMessages) {
  std::string s = Header();
  Msg(&s, 'B', FlagBits(0, {}));
  Definitions(&s);
  Msg(&s, 'A', Subscribe(1, 7, "thing"));
  Msg(&s, 'D', Thing(7, 10, 1.0f, 2.5f, 3.0f, 4, 5, true));
  Msg(&s, 'D', Thing(7, 20, 1.0f, -0.5f, 3.0f, 6, 7, false));  // padding left out
  std::string log;
  log.push_back('6');
  Put<std::uint64_t>(&log, 15);
  Msg(&s, 'L', log + "a logged string");
  std::string tagged;
  tagged.push_back('4');
  Put<std::uint16_t>(&tagged, 3);
  Put<std::uint64_t>(&tagged, 16);
  Msg(&s, 'C', tagged + "tagged");
  Msg(&s, 'P', Param("int32_t TC_G_ENABLE", 1));  // a change in the data section
  std::string drop;
  Put<std::uint16_t>(&drop, 250);
  Msg(&s, 'O', drop);
  Msg(&s, 'Z', "whatever this is");  // unknown: skipped by its size, counted
  std::string rm;
  Put<std::uint16_t>(&rm, 7);
  Msg(&s, 'R', rm);
  Msg(&s, 'A', Subscribe(1, 9, "thing"));  // the same instance subscribed again
  Msg(&s, 'D', Thing(9, 30, 0.0f, 8.0f, 0.0f, 0, 9, true));

  File f;
  const std::vector<Visit> v = Collect(s, &f);
  ASSERT_EQ(v.size(), 3u);
  EXPECT_EQ(v[0].t, 10);
  EXPECT_EQ(v[0].y, 2.5);
  EXPECT_EQ(v[0].arr1, 5);
  EXPECT_EQ(v[1].y, -0.5);  // read although the message stopped before the padding
  EXPECT_EQ(v[1].arr1, 7);
  EXPECT_EQ(v[2].msg_id, 9);
  EXPECT_EQ(v[2].multi_id, 1);
  EXPECT_EQ(v[2].y, 8);
  ASSERT_EQ(f.subscriptions.size(), 2u);
  EXPECT_TRUE(f.subscriptions[0].removed);
  EXPECT_FALSE(f.subscriptions[1].removed);
  EXPECT_EQ(f.subscriptions[0].data_messages, 2u);
  EXPECT_EQ(f.removed, 1u);
  const Format& thing = f.formats.at("thing");
  EXPECT_EQ(thing.size, 8u + 12u + 2u + 3u);
  EXPECT_EQ(thing.size_no_padding, 22u);
  ASSERT_EQ(f.strings.size(), 2u);
  EXPECT_EQ(f.strings[0].text, "a logged string");
  EXPECT_EQ(f.strings[0].level, '6');
  EXPECT_EQ(f.strings[1].tag, std::optional<std::uint16_t>(3));
  EXPECT_EQ(f.parameters.at("TC_G_ENABLE").value, 0);  // the value at the start of the log
  EXPECT_EQ(f.parameter_changes, 1u);
  ASSERT_EQ(f.changes.size(), 1u);  // with the time of the data message before it (t = 20)
  EXPECT_EQ(f.changes[0].parameter.name, "TC_G_ENABLE");
  EXPECT_EQ(f.changes[0].parameter.value, 1);
  EXPECT_EQ(f.changes[0].timestamp_us, 20u);
  EXPECT_EQ(f.dropouts, 1u);
  EXPECT_EQ(f.dropout_ms, 250u);
  EXPECT_EQ(f.unknown_messages, 1u);
  EXPECT_FALSE(f.truncated);
}

TEST(ULogFormat, AppendedDataContinuesTheDataSection) {
  // The data section ends at the first appended offset; a message that runs past it is cut
  // (counted), and reading goes on at the offset.
  std::string s = Header();
  const std::size_t flags_at = s.size();
  Msg(&s, 'B', FlagBits(1, {0}));  // offset patched below
  Definitions(&s);
  Msg(&s, 'A', Subscribe(0, 3, "thing"));
  Msg(&s, 'D', Thing(3, 100, 0, 1, 0, 0, 1, true));
  std::string cut;
  Msg(&cut, 'D', Thing(3, 200, 0, 2, 0, 0, 2, true));
  s += cut.substr(0, 10);  // the logger stopped mid-message here
  const std::uint64_t appended = s.size();
  Msg(&s, 'D', Thing(3, 300, 0, 3, 0, 0, 3, true));
  std::memcpy(&s[flags_at + 3 + 16], &appended, 8);

  File f;
  const std::vector<Visit> v = Collect(s, &f);
  ASSERT_EQ(v.size(), 2u);
  EXPECT_EQ(v[0].t, 100);
  EXPECT_EQ(v[1].t, 300);
  EXPECT_EQ(v[1].y, 3);
  EXPECT_EQ(f.cut_messages, 1u);
  EXPECT_EQ(f.appended_offsets[0], appended);
  EXPECT_FALSE(f.truncated);
}

TEST(ULogFormat, AppendedOffsetsOutOfOrderAreRefusedWithTheOffset) {
  std::string s = Header();
  Msg(&s, 'B', FlagBits(1, {1u << 20}));  // beyond the file
  Definitions(&s);
  try {
    (void)Parse(s, "test.ulg", {});
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("offset 16"), std::string::npos) << m;
    EXPECT_NE(m.find("out of order or beyond the file"), std::string::npos) << m;
  }
}

}  // namespace
}  // namespace thermocal::chamber::ulog
