// rcfd_ros: the structure of a ROS bag (format 2.0) checked before the rosbag library reads it.
//
// The format (http://wiki.ros.org/Bags/Format/2.0): "#ROSBAG V2.0\n", then records. A record is
// a 4-byte header length, the header (fields: a 4-byte length, then "name=value"), a 4-byte data
// length and the data. Its `op` field says what it is:
//   0x03 bag header  index_pos (8), conn_count (4), chunk_count (4)       first record
//   0x05 chunk       compression ("none" | "bz2" | "lz4"), size (4)      data: records 0x02/0x07
//   0x04 index data  ver (4) = 1, conn (4), count (4)                    data: count x 12 bytes
//                    (time 8, offset 4 into the uncompressed chunk); they follow their chunk
//   0x07 connection  conn (4), topic                                     data: a header
//   0x02 message     conn (4), time (8)                                  inside chunks
//   0x06 chunk info  ver (4) = 1, chunk_pos (8), start/end_time (8), count (4)
//                    data: count x (conn 4, count 4)
// rosbag trusts the lengths and positions: an index entry's offset, a chunk position or a header
// length that lies makes it read out of bounds (a segmentation fault found by the fuzz target
// transition_bag). This walks every record of the file and of every chunk, decompressed, with
// bounds checks, checks that every position rosbag follows lands on a record of the kind it
// expects, and walks every message against its connection's definition (Schema, below).
#include <bzlib.h>
#include <roslz4/lz4s.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "rcfd_ros/bag_io.h"

namespace rcfd_ros {

namespace {

constexpr uint8_t kMessage = 0x02, kBagHeader = 0x03, kIndex = 0x04, kChunk = 0x05, kChunkInfo = 0x06,
                  kConnection = 0x07;
constexpr const char kMagic[] = "#ROSBAG V2.0\n";
constexpr size_t kMagicSize = sizeof kMagic - 1;

struct Record {
  uint64_t at = 0;  // offset of its header length (in the file, or in the chunk's uncompressed data)
  uint8_t op = 0;
  std::map<std::string, std::string> fields;
  uint64_t data_at = 0;
  uint32_t data_size = 0;
  uint64_t end = 0;  // offset just past it
};

// A message type from a connection's message_definition (the text rosbag stores with each
// connection: the root type's fields, then "MSG: pkg/Type" sections for the nested types), and a
// walk of a serialised message against it. ROS deserialisation resizes an array to the length the
// bytes claim before reading it: a corrupted length asks for gigabytes (found by the fuzz target
// transition_bag). The walk checks that every length fits in the bytes that remain.
class Schema {
 public:
  struct Field {
    std::string name, type;
    bool array = false;
    uint64_t fixed = 0;  // an array of fixed length (no length prefix); 0: variable
  };

  // "" when the definition parses, else what is wrong
  std::string parse(const std::string& root, const std::string& text) {
    root_ = root;
    std::string type = root, line;
    std::istringstream in(text);
    types_[type];
    while (std::getline(in, line)) {
      if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
      std::istringstream ls(line);
      std::string t, name;
      if (!(ls >> t)) continue;
      if (t.find_first_not_of('=') == std::string::npos) continue;  // a section separator
      if (t == "MSG:") {
        if (!(ls >> type)) return "a MSG: line without a type";
        types_[type];
        continue;
      }
      if (!(ls >> name)) return "field type '" + t + "' without a name";
      if (line.find('=') != std::string::npos) continue;  // a constant
      Field f;
      f.name = name;
      if (const auto br = t.find('['); br != std::string::npos) {
        if (t.back() != ']') return "bad array type '" + t + "'";
        const std::string n = t.substr(br + 1, t.size() - br - 2);
        f.array = true;
        if (!n.empty()) {
          if (n.find_first_not_of("0123456789") != std::string::npos || n.size() > 9)
            return "bad array length in '" + t + "'";
          f.fixed = std::stoull(n);
        }
        t.erase(br);
      }
      f.type = resolve(t, type);
      types_[type].push_back(f);
    }
    for (const auto& [tn, fields] : types_)
      for (const Field& f : fields)
        if (!builtin_size(f.type) && f.type != "string" && !types_.count(f.type))
          return "field '" + f.name + "' of " + tn + " has type " + f.type + ", which the definition does not define";
    return "";
  }

  // "" when `n` bytes are one message of the root type, else what is wrong
  std::string check(const char* p, uint64_t n) const {
    uint64_t at = 0;
    std::string why = walk(root_, p, n, at, 0);
    if (why.empty() && at != n)
      why = "the message holds " + std::to_string(n) + " bytes, its fields " + std::to_string(at);
    return why;
  }

 private:
  static uint64_t builtin_size(const std::string& t) {
    static const std::map<std::string, uint64_t> sizes = {{"bool", 1},    {"int8", 1},    {"uint8", 1},   {"byte", 1},
                                                          {"char", 1},    {"int16", 2},   {"uint16", 2},  {"int32", 4},
                                                          {"uint32", 4},  {"float32", 4}, {"int64", 8},   {"uint64", 8},
                                                          {"float64", 8}, {"time", 8},    {"duration", 8}};
    const auto it = sizes.find(t);
    return it == sizes.end() ? 0 : it->second;
  }
  static std::string resolve(const std::string& t, const std::string& in_type) {
    if (builtin_size(t) || t == "string" || t.find('/') != std::string::npos) return t;
    if (t == "Header") return "std_msgs/Header";
    const auto slash = in_type.find('/');
    return slash == std::string::npos ? t : in_type.substr(0, slash) + "/" + t;
  }

  std::string walk(const std::string& type, const char* p, uint64_t n, uint64_t& at, int depth) const {
    if (depth > 32) return "message types nested more than 32 deep";
    for (const Field& f : types_.at(type)) {
      uint64_t count = 1;
      if (f.array && f.fixed) {
        count = f.fixed;
      } else if (f.array) {
        if (n - at < 4) return "field '" + f.name + "': its length is cut off";
        uint32_t c;
        std::memcpy(&c, p + at, 4);
        at += 4;
        count = c;
      }
      const uint64_t left = n - at;
      if (const uint64_t size = builtin_size(f.type)) {
        if (count > left / size)
          return "field '" + f.name + "' claims " + std::to_string(count) + " values of " + std::to_string(size) +
                 " bytes in " + std::to_string(left) + " remaining bytes";
        at += count * size;
      } else if (f.type == "string") {
        if (count > left / 4)
          return "field '" + f.name + "' claims " + std::to_string(count) + " strings in " + std::to_string(left) +
                 " remaining bytes";
        for (uint64_t i = 0; i < count; ++i) {
          if (n - at < 4) return "field '" + f.name + "': a string's length is cut off";
          uint32_t len;
          std::memcpy(&len, p + at, 4);
          at += 4;
          if (len > n - at)
            return "field '" + f.name + "': a string of " + std::to_string(len) + " bytes in " +
                   std::to_string(n - at) + " remaining bytes";
          at += len;
        }
      } else {
        if (count > left + 1)
          return "field '" + f.name + "' claims " + std::to_string(count) + " messages in " + std::to_string(left) +
                 " remaining bytes";
        for (uint64_t i = 0; i < count; ++i) {
          const std::string why = walk(f.type, p, n, at, depth + 1);
          if (!why.empty()) return f.name + "." + why;
        }
      }
    }
    return "";
  }

  std::string root_;
  std::map<std::string, std::vector<Field>> types_;
};

class Checker {
 public:
  Checker(std::string path) : path_(std::move(path)) {}
  [[noreturn]] void fail(const std::string& where, const std::string& what) const {
    throw std::runtime_error("bag " + path_ + ": not a readable ROS bag: " + where + ": " + what);
  }

  static uint32_t u32(const char* p) {
    uint32_t v;
    std::memcpy(&v, p, 4);
    return v;
  }
  static uint64_t u64(const char* p) {
    uint64_t v;
    std::memcpy(&v, p, 8);
    return v;
  }

  // one record of `buf` (size n) at `at`; `where` names the file or the chunk
  Record record(const char* buf, uint64_t n, uint64_t at, const std::string& where) const {
    Record r;
    r.at = at;
    const std::string here = where + ", record at byte " + std::to_string(at);
    if (n - at < 4) fail(here, "the header length is cut off");
    const uint32_t hlen = u32(buf + at);
    if (hlen > n - at - 4) fail(here, "header length " + std::to_string(hlen) + " runs past the end");
    uint64_t p = at + 4;
    const uint64_t hend = p + hlen;
    while (p < hend) {
      if (hend - p < 4) fail(here, "a header field's length is cut off");
      const uint32_t flen = u32(buf + p);
      p += 4;
      if (flen > hend - p) fail(here, "header field length " + std::to_string(flen) + " runs past the header");
      const char* f = buf + p;
      const void* eq = std::memchr(f, '=', flen);
      if (!eq) fail(here, "a header field without '='");
      const size_t name_len = static_cast<size_t>(static_cast<const char*>(eq) - f);
      r.fields[std::string(f, name_len)] = std::string(f + name_len + 1, flen - name_len - 1);
      p += flen;
    }
    const auto op = r.fields.find("op");
    if (op == r.fields.end() || op->second.size() != 1) fail(here, "no one-byte op field");
    r.op = static_cast<uint8_t>(op->second[0]);
    if (n - hend < 4) fail(here, "the data length is cut off");
    r.data_size = u32(buf + hend);
    r.data_at = hend + 4;
    if (r.data_size > n - r.data_at) fail(here, "data length " + std::to_string(r.data_size) + " runs past the end");
    r.end = r.data_at + r.data_size;
    return r;
  }

  // a field of a fixed size (a fixed-size integer or time)
  const std::string& field(const Record& r, const char* name, size_t size, const std::string& where) const {
    const auto it = r.fields.find(name);
    const std::string here = where + ", record at byte " + std::to_string(r.at) + " (op " + std::to_string(r.op) + ")";
    if (it == r.fields.end()) fail(here, std::string("no field '") + name + "'");
    if (size && it->second.size() != size)
      fail(here, std::string("field '") + name + "' holds " + std::to_string(it->second.size()) + " bytes, expected " +
                     std::to_string(size));
    return it->second;
  }

  // The chunk's records, decompressed. Memory follows what the data really holds, not the size the
  // header states (a corrupted size asked this check for 4 GB, found by the fuzz target).
  std::string decompress(const std::string& compression, const char* data, uint32_t size, uint32_t want,
                         const std::string& where) const {
    auto wrong = [&](const std::string& how) {
      fail(where,
           compression + " data does not decompress to the stated " + std::to_string(want) + " bytes (" + how + ")");
    };
    if (compression == "none") {
      if (size != want) fail(where, "stored size " + std::to_string(size) + ", header says " + std::to_string(want));
      return std::string(data, size);
    }
    if (compression == "lz4") {
      // LZ4 expands at most 255-fold
      if (want / 255 > size + 64) wrong("more than lz4 can expand " + std::to_string(size) + " bytes to");
      std::string out(want, '\0');
      unsigned int got = want;
      const int rc = roslz4_buffToBuffDecompress(const_cast<char*>(data), size, out.empty() ? nullptr : &out[0], &got);
      if (rc != ROSLZ4_OK || got != want) wrong("roslz4 status " + std::to_string(rc));
      return out;
    }
    if (compression != "bz2") fail(where, "compression '" + compression + "', expected none, bz2 or lz4");
    // bzip2 may expand far more: the output grows as it is produced, up to one byte past the
    // stated size (which shows a stream longer than stated)
    bz_stream s = {};
    if (BZ2_bzDecompressInit(&s, 0, 0) != BZ_OK) wrong("bzip2 cannot start");
    s.next_in = const_cast<char*>(data);
    s.avail_in = size;
    std::string out(std::min<uint64_t>(static_cast<uint64_t>(want) + 1, 1u << 20), '\0');
    size_t produced = 0;
    int rc = BZ_OK;
    while (rc == BZ_OK) {
      if (produced == out.size()) {
        if (out.size() > want) break;
        out.resize(std::min<uint64_t>(static_cast<uint64_t>(want) + 1, 2 * out.size()));
      }
      s.next_out = &out[produced];
      s.avail_out = static_cast<unsigned int>(out.size() - produced);
      rc = BZ2_bzDecompress(&s);
      produced = out.size() - s.avail_out;
      if (rc == BZ_OK && s.avail_in == 0 && s.avail_out > 0) break;  // input used up before the stream's end
    }
    BZ2_bzDecompressEnd(&s);
    if (rc != BZ_STREAM_END || produced != want)
      wrong(rc == BZ_STREAM_END ? std::to_string(produced) + " bytes" : "bzip2 status " + std::to_string(rc));
    out.resize(want);
    return out;
  }

  void check(const std::string& bytes) {
    const char* buf = bytes.data();
    const uint64_t n = bytes.size();
    if (n < kMagicSize || std::memcmp(buf, kMagic, kMagicSize) != 0)
      fail("byte 0", "expected the version line '#ROSBAG V2.0'");
    std::vector<Record> top;
    for (uint64_t at = kMagicSize; at < n;) {
      top.push_back(record(buf, n, at, "file"));
      at = top.back().end;
    }
    if (top.empty() || top[0].op != kBagHeader) fail("file", "the first record is not the bag header");
    const Record& h = top[0];
    const uint64_t index_pos = u64(field(h, "index_pos", 8, "file").data());
    const uint32_t conn_count = u32(field(h, "conn_count", 4, "file").data());
    const uint32_t chunk_count = u32(field(h, "chunk_count", 4, "file").data());
    if (index_pos == 0)
      fail("bag header", "the bag is not indexed (index_pos 0: a recording that did not close; run rosbag reindex)");

    std::map<uint64_t, size_t> at_record;  // file offset -> index in top
    for (size_t i = 0; i < top.size(); ++i) at_record[top[i].at] = i;
    std::set<uint32_t> connections;
    std::map<uint64_t, size_t> chunk_index_records;  // chunk position -> index records after it
    // the connections of the index section first: the message types every chunk's messages follow
    for (size_t i = 1; i < top.size(); ++i) {
      const Record& r = top[i];
      if (r.op != kConnection) continue;
      const uint32_t conn = u32(field(r, "conn", 4, "file").data());
      connections.insert(conn);
      field(r, "topic", 0, "file");
      record_header(buf + r.data_at, r.data_size, "connection record at byte " + std::to_string(r.at), conn);
    }
    for (size_t i = 1; i < top.size(); ++i) {
      const Record& r = top[i];
      const std::string where = "file";
      if (r.op == kConnection) {
        // read above
      } else if (r.op == kChunk) {
        const std::string cw = "chunk at byte " + std::to_string(r.at);
        const std::string data = decompress(field(r, "compression", 0, where), buf + r.data_at, r.data_size,
                                            u32(field(r, "size", 4, where).data()), cw);
        // the records inside: bounds-checked; at each, whether a message record is at or after it
        // (rosbag skips connection records from an index entry's offset until a message)
        std::vector<Record> inner;
        for (uint64_t p = 0; p < data.size();) {
          inner.push_back(record(data.data(), data.size(), p, cw));
          const Record& ir = inner.back();
          if (ir.op == kMessage) {
            const uint32_t conn = u32(field(ir, "conn", 4, cw).data());
            field(ir, "time", 8, cw);
            const auto sc = schemas_.find(conn);
            if (sc == schemas_.end())
              fail(cw + ", record at byte " + std::to_string(ir.at),
                   "a message of connection " + std::to_string(conn) + ", which has no connection record before it");
            const std::string why = sc->second.check(data.data() + ir.data_at, ir.data_size);
            if (!why.empty())
              fail(cw + ", message at byte " + std::to_string(ir.at) + " on topic " + topics_[conn], why);
          } else if (ir.op == kConnection) {
            const uint32_t conn = u32(field(ir, "conn", 4, cw).data());
            connections.insert(conn);
            record_header(data.data() + ir.data_at, ir.data_size,
                          cw + ", connection record at byte " + std::to_string(ir.at), conn);
          } else {
            fail(cw + ", record at byte " + std::to_string(ir.at), "op " + std::to_string(ir.op) + " inside a chunk");
          }
          p = ir.end;
        }
        std::set<uint64_t> reaches_message;
        bool later = false;
        for (auto it = inner.rbegin(); it != inner.rend(); ++it) {
          later = later || it->op == kMessage;
          if (later) reaches_message.insert(it->at);
        }
        // its index records follow it: every offset is a record that leads to a message
        size_t k = i + 1;
        for (; k < top.size() && top[k].op == kIndex; ++k) {
          const Record& ix = top[k];
          const std::string iw = "index record at byte " + std::to_string(ix.at);
          if (u32(field(ix, "ver", 4, where).data()) != 1) fail(iw, "index version is not 1");
          pending_connections_.insert(u32(field(ix, "conn", 4, where).data()));
          const uint32_t count = u32(field(ix, "count", 4, where).data());
          if (static_cast<uint64_t>(count) * 12 != ix.data_size)
            fail(iw, std::to_string(count) + " entries in " + std::to_string(ix.data_size) + " bytes (12 each)");
          for (uint32_t e = 0; e < count; ++e) {
            const uint32_t off = u32(buf + ix.data_at + 12ull * e + 8);
            if (!reaches_message.count(off))
              fail(iw, "entry " + std::to_string(e) + " points at byte " + std::to_string(off) + " of the " + cw +
                           ", where no message record starts");
          }
        }
        chunk_index_records[r.at] = k - i - 1;
        i = k - 1;
      } else if (r.op == kIndex) {
        fail("index record at byte " + std::to_string(r.at), "not after a chunk");
      } else if (r.op == kChunkInfo) {
        // checked below, where the index section is walked
      } else if (r.op == kBagHeader) {
        fail("record at byte " + std::to_string(r.at), "a second bag header");
      } else if (r.op != kMessage) {  // unchunked messages are not read through the index; tolerated
        fail("record at byte " + std::to_string(r.at), "unknown op " + std::to_string(r.op));
      }
    }
    // the index section: conn_count connection records, then chunk_count chunk infos
    const auto start = at_record.find(index_pos);
    if (start == at_record.end())
      fail("bag header", "index_pos " + std::to_string(index_pos) + " is not the start of a record");
    size_t i = start->second;
    for (uint32_t c = 0; c < conn_count; ++c, ++i)
      if (i >= top.size() || top[i].op != kConnection)
        fail("index section",
             "expected " + std::to_string(conn_count) + " connection records at index_pos, found " + std::to_string(c));
    for (uint32_t c = 0; c < chunk_count; ++c, ++i) {
      if (i >= top.size() || top[i].op != kChunkInfo)
        fail("index section",
             "expected " + std::to_string(chunk_count) + " chunk info records, found " + std::to_string(c));
      const Record& ci = top[i];
      const std::string cw = "chunk info at byte " + std::to_string(ci.at);
      if (u32(field(ci, "ver", 4, "file").data()) != 1) fail(cw, "chunk info version is not 1");
      const uint64_t pos = u64(field(ci, "chunk_pos", 8, "file").data());
      field(ci, "start_time", 8, "file");
      field(ci, "end_time", 8, "file");
      const uint32_t count = u32(field(ci, "count", 4, "file").data());
      if (static_cast<uint64_t>(count) * 8 != ci.data_size)
        fail(cw, std::to_string(count) + " connection counts in " + std::to_string(ci.data_size) + " bytes (8 each)");
      const auto chunk = chunk_index_records.find(pos);
      if (chunk == chunk_index_records.end())
        fail(cw, "chunk_pos " + std::to_string(pos) + " is not the start of a chunk");
      if (chunk->second < count)
        fail(cw, "the chunk is followed by " + std::to_string(chunk->second) + " index records, expected " +
                     std::to_string(count));
      for (uint32_t e = 0; e < count; ++e) pending_connections_.insert(u32(buf + ci.data_at + 8ull * e));
    }
    for (uint32_t c : pending_connections_)
      if (!connections.count(c)) fail("index", "connection " + std::to_string(c) + " has no connection record");
  }

  // a connection record's data is a header of its own (topic, type, md5sum, message_definition):
  // the message type of the connection is read from it
  void record_header(const char* p, uint32_t n, const std::string& where, uint32_t conn) {
    std::map<std::string, std::string> f;
    for (uint32_t q = 0; q < n;) {
      if (n - q < 4) fail(where, "a connection header field's length is cut off");
      const uint32_t flen = u32(p + q);
      q += 4;
      if (flen > n - q) fail(where, "connection header field length " + std::to_string(flen) + " runs past its end");
      const void* eq = std::memchr(p + q, '=', flen);
      if (!eq) fail(where, "a connection header field without '='");
      const size_t name_len = static_cast<size_t>(static_cast<const char*>(eq) - (p + q));
      f[std::string(p + q, name_len)] = std::string(p + q + name_len + 1, flen - name_len - 1);
      q += flen;
    }
    if (schemas_.count(conn)) return;
    if (!f.count("type") || !f.count("message_definition"))
      fail(where, "no type or message_definition for connection " + std::to_string(conn));
    Schema sc;
    const std::string why = sc.parse(f["type"], f["message_definition"]);
    if (!why.empty()) fail(where, "the message definition of " + f["type"] + ": " + why);
    schemas_.emplace(conn, std::move(sc));
    topics_[conn] = f.count("topic") ? f["topic"] : "";
  }

 private:
  std::string path_;
  std::set<uint32_t> pending_connections_;
  std::map<uint32_t, Schema> schemas_;
  std::map<uint32_t, std::string> topics_;
};

}  // namespace

void check_bag_structure(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("bag " + path + ": cannot open");
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw std::runtime_error("bag " + path + ": cannot read");
  Checker(path).check(bytes);
}

}  // namespace rcfd_ros
