// RTDE wire format: field codec against hand-computed big-endian bytes, strict Reader/Writer and
// the stream framer (partial, malformed, oversized).
#include <gtest/gtest.h>

#include <array>
#include <cstring>
#include <vector>

#include "semsafe/error.hpp"
#include "semsafe/rtde/client.hpp"
#include "semsafe/rtde/protocol.hpp"

using namespace semsafe::rtde;

namespace {
std::vector<std::uint8_t> bytes_of(std::initializer_list<int> b) {
  std::vector<std::uint8_t> v;
  for (int x : b) v.push_back(static_cast<std::uint8_t>(x));
  return v;
}
}  // namespace

TEST(RtdeProtocol, TypeNamesAndSizesFollowTheGuide) {
  const struct {
    const char* name;
    std::size_t size;
  } rows[] = {{"BOOL", 1},      {"UINT8", 1},      {"UINT32", 4},        {"UINT64", 8},
              {"INT32", 4},     {"DOUBLE", 8},     {"VECTOR3D", 24},     {"VECTOR6D", 48},
              {"VECTOR6INT32", 24}, {"VECTOR6UINT32", 24}};
  for (const auto& r : rows) {
    const FieldType t = field_type_from_name(r.name);
    ASSERT_NE(t, FieldType::kInvalid) << r.name;
    EXPECT_EQ(field_type_size(t), r.size) << r.name;
    EXPECT_STREQ(field_type_name(t), r.name);
  }
  EXPECT_EQ(field_type_from_name("NOT_FOUND"), FieldType::kNotFound);
  EXPECT_EQ(field_type_from_name("IN_USE"), FieldType::kInUse);
  EXPECT_EQ(field_type_from_name("STRING"), FieldType::kInvalid);  // never in a data package
  EXPECT_EQ(static_cast<int>(PacketType::kDataPackage), 'U');
  EXPECT_EQ(static_cast<int>(PacketType::kRequestProtocolVersion), 'V');
  EXPECT_EQ(static_cast<int>(PacketType::kGetUrcontrolVersion), 'v');
}

TEST(RtdeProtocol, EveryFieldTypeEncodesBigEndianAndRoundTrips) {
  std::array<std::uint8_t, 48> w{};
  // DOUBLE 1.0 = 0x3FF0000000000000 (IEEE-754), -2.5 = 0xC004000000000000.
  const double one = 1.0;
  encode_field(FieldType::kDouble, &one, w.data());
  EXPECT_EQ(std::vector<std::uint8_t>(w.begin(), w.begin() + 8), bytes_of({0x3F, 0xF0, 0, 0, 0, 0, 0, 0}));
  const double v3[3] = {-2.5, 0.0, 1.0};
  encode_field(FieldType::kVector3d, v3, w.data());
  EXPECT_EQ(std::vector<std::uint8_t>(w.begin(), w.begin() + 8), bytes_of({0xC0, 0x04, 0, 0, 0, 0, 0, 0}));
  double back3[3] = {};
  decode_field(FieldType::kVector3d, w.data(), back3);
  EXPECT_EQ(back3[0], -2.5);
  EXPECT_EQ(back3[2], 1.0);
  const std::int32_t i = -2;
  encode_field(FieldType::kInt32, &i, w.data());
  EXPECT_EQ(std::vector<std::uint8_t>(w.begin(), w.begin() + 4), bytes_of({0xFF, 0xFF, 0xFF, 0xFE}));
  const std::uint32_t u = 0x01020304u;
  encode_field(FieldType::kUint32, &u, w.data());
  EXPECT_EQ(std::vector<std::uint8_t>(w.begin(), w.begin() + 4), bytes_of({1, 2, 3, 4}));
  const std::uint64_t u64 = 0x0102030405060708ull;
  encode_field(FieldType::kUint64, &u64, w.data());
  EXPECT_EQ(std::vector<std::uint8_t>(w.begin(), w.begin() + 8), bytes_of({1, 2, 3, 4, 5, 6, 7, 8}));
  const std::uint8_t b = 7;
  encode_field(FieldType::kBool, &b, w.data());
  EXPECT_EQ(w[0], 1);  // BOOL is normalised to 0/1
  encode_field(FieldType::kUint8, &b, w.data());
  EXPECT_EQ(w[0], 7);
  const std::int32_t vi[6] = {-1, 2, -3, 4, -5, 2147483647};
  encode_field(FieldType::kVector6Int32, vi, w.data());
  EXPECT_EQ(std::vector<std::uint8_t>(w.begin() + 20, w.begin() + 24), bytes_of({0x7F, 0xFF, 0xFF, 0xFF}));
  std::int32_t vib[6] = {};
  decode_field(FieldType::kVector6Int32, w.data(), vib);
  for (int k = 0; k < 6; ++k) EXPECT_EQ(vib[k], vi[k]);
  const std::uint32_t vu[6] = {0, 1, 2, 0xFFFFFFFFu, 5, 6};
  encode_field(FieldType::kVector6Uint32, vu, w.data());
  std::uint32_t vub[6] = {};
  decode_field(FieldType::kVector6Uint32, w.data(), vub);
  for (int k = 0; k < 6; ++k) EXPECT_EQ(vub[k], vu[k]);
  const double v6[6] = {1e-300, -0.0, 3.14159, 1e300, -7.0, 0.5};
  encode_field(FieldType::kVector6d, v6, w.data());
  double v6b[6] = {};
  decode_field(FieldType::kVector6d, w.data(), v6b);
  for (int k = 0; k < 6; ++k) EXPECT_EQ(std::memcmp(&v6b[k], &v6[k], 8), 0);
}

TEST(RtdeProtocol, WriterAndReaderAreStrict) {
  std::array<std::uint8_t, 8> buf{};
  Writer w(buf.data(), buf.size());
  w.begin(PacketType::kRequestProtocolVersion);
  w.u16(2);
  ASSERT_TRUE(w.finish());
  EXPECT_EQ(std::vector<std::uint8_t>(buf.begin(), buf.begin() + 5), bytes_of({0, 5, 'V', 0, 2}));
  w.u32(1);  // 9 bytes > 8: overflow, never written past the end
  EXPECT_TRUE(w.overflow());
  EXPECT_FALSE(w.finish());

  const auto data = bytes_of({0, 1, 2});
  Reader r(data.data(), data.size());
  std::uint16_t a = 0;
  EXPECT_TRUE(r.u16(a));
  EXPECT_EQ(a, 1);
  std::uint32_t b = 0;
  EXPECT_FALSE(r.u32(b));  // truncated: 1 byte left
  std::string_view s;
  EXPECT_FALSE(r.bytes(2, s));
  EXPECT_TRUE(r.bytes(1, s));
  EXPECT_EQ(r.remaining(), 0u);
}

TEST(RtdeProtocol, FramerSplitsStreamsAndRejectsBadHeaders) {
  PacketFramer<> f;
  // two packets delivered in three pieces
  const auto stream = bytes_of({0, 4, 'S', 9, 0, 3, 'P'});
  PacketView p;
  std::memcpy(f.write_area(), stream.data(), 2);
  f.commit(2);
  EXPECT_EQ(f.next(p), Errc::kTimeout);
  std::memcpy(f.write_area(), stream.data() + 2, 3);
  f.commit(3);
  ASSERT_EQ(f.next(p), Errc::kOk);
  EXPECT_EQ(p.type, 'S');
  ASSERT_EQ(p.payload_size, 1u);
  EXPECT_EQ(p.payload[0], 9);
  EXPECT_EQ(f.next(p), Errc::kTimeout);  // 1 byte of the next header
  std::memcpy(f.write_area(), stream.data() + 5, 2);
  f.commit(2);
  ASSERT_EQ(f.next(p), Errc::kOk);
  EXPECT_EQ(p.type, 'P');
  EXPECT_EQ(p.payload_size, 0u);

  PacketFramer<> bad;
  const auto small = bytes_of({0, 2, 'U'});
  std::memcpy(bad.write_area(), small.data(), small.size());
  bad.commit(small.size());
  EXPECT_EQ(bad.next(p), Errc::kMalformed);

  PacketFramer<> big;
  const auto huge = bytes_of({0xFF, 0xFF, 'U'});
  std::memcpy(big.write_area(), huge.data(), huge.size());
  big.commit(huge.size());
  EXPECT_EQ(big.next(p), Errc::kOversized);
}

TEST(RtdeProtocol, SetupAnswerErrorsNameTheField) {
  const std::vector<std::string> names = {"timestamp", "actual_qq", "input_int_register_24"};
  try {
    Recipe::from_setup_answer(1, names, "DOUBLE,NOT_FOUND,INT32", "setup_outputs");
    FAIL() << "no exception";
  } catch (const semsafe::Error& e) {
    EXPECT_NE(std::string(e.what()).find("'actual_qq' NOT_FOUND"), std::string::npos) << e.what();
  }
  try {
    Recipe::from_setup_answer(1, names, "DOUBLE,DOUBLE,IN_USE", "setup_inputs");
    FAIL() << "no exception";
  } catch (const semsafe::Error& e) {
    EXPECT_NE(std::string(e.what()).find("'input_int_register_24' IN_USE"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Recipe::from_setup_answer(1, names, "DOUBLE,DOUBLE", "x"), semsafe::Error);        // count
  EXPECT_THROW(Recipe::from_setup_answer(1, names, "DOUBLE,FLOAT,INT32", "x"), semsafe::Error);   // type
  Recipe r = Recipe::from_setup_answer(3, names, "DOUBLE,VECTOR6D,INT32", "x");
  EXPECT_EQ(r.payload_size(), 8u + 48u + 4u);
  EXPECT_EQ(r.fields()[2].offset, 56);
  std::int32_t v = 0;
  EXPECT_EQ(r.set(2, std::int32_t{-9}), Errc::kOk);
  EXPECT_EQ(r.get(2, v), Errc::kOk);
  EXPECT_EQ(v, -9);
  double d = 0;
  EXPECT_EQ(r.get(2, d), Errc::kTypeMismatch);
  EXPECT_EQ(r.get(7, d), Errc::kInvalidArgument);
}
