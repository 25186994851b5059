// drtr/io/colossus_decoder.hpp: cuts a Navtech Colossus TCP byte stream into messages.
//
// A TCP capture is a byte stream with no record boundaries: reads split messages anywhere, a
// capture may start mid-message, and a damaged one may hold stray bytes. The decoder accepts the
// stream in chunks of any size (feed), hands out whole messages (next) and, at the end (finish),
// reports a message cut off by the end of the stream. Framing (colossus_message.hpp) is: find the
// 16-byte signature, read version/type/size, take the payload.
//
// Problems are StreamIssues. With Options::resynchronise (the default) the decoder records them
// and carries on: bytes before a signature are skipped; a header with a bad version or an
// oversized payload is skipped by resuming the signature search right after its signature, so
// one corrupt size field cannot swallow the messages behind it. Without it, the first issue
// throws Error. Either way the decoder never reads out of bounds, always makes progress, and
// holds at most one incomplete message plus the unread part of the last chunk fed.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/io/colossus_message.hpp"

namespace drtr {

/// What went wrong at some place in a stream.
enum class StreamIssueKind {
  kGarbageSkipped,    ///< bytes that are not part of any message were skipped
  kBadVersion,        ///< a header with a protocol version other than 1
  kOversizedPayload,  ///< a header whose payload size exceeds Options::max_payload_bytes
  kTruncatedMessage,  ///< the stream ended inside a message
  kMalformedPayload,  ///< a framed message whose payload did not parse (reported by consumers)
};

inline const char* to_string(StreamIssueKind kind) {
  switch (kind) {
    case StreamIssueKind::kGarbageSkipped: return "garbage skipped";
    case StreamIssueKind::kBadVersion: return "bad version";
    case StreamIssueKind::kOversizedPayload: return "oversized payload";
    case StreamIssueKind::kTruncatedMessage: return "truncated message";
    case StreamIssueKind::kMalformedPayload: return "malformed payload";
  }
  return "issue";
}

/// One problem found in a stream.
struct StreamIssue {
  std::uint64_t offset = 0;  ///< [bytes] stream offset where the problem starts
  StreamIssueKind kind = StreamIssueKind::kGarbageSkipped;
  std::string message;       ///< a complete sentence naming the problem and its offset
  /// [bytes] stream bytes dropped because of this issue (skipped garbage, a bad header's
  /// signature, a truncated tail; 0 for a malformed payload, whose message was framed).
  std::uint64_t length = 0;
};

class ColossusStreamDecoder {
 public:
  struct Options {
    /// [bytes] largest payload accepted. The biggest real message is one 16-bit azimuth of a
    /// long-range radar (14 + 2 * 65535 bins < 128 KiB); 1 MiB leaves room for protobuf-carrying
    /// messages while a corrupt 32-bit size (up to 4 GiB) cannot make the decoder buffer
    /// gigabytes waiting for a payload that never comes.
    std::size_t max_payload_bytes = std::size_t(1) << 20;
    /// On: record issues and resynchronise on the next signature. Off: throw Error at the first.
    bool resynchronise = true;
    /// Issues kept in issues(); later ones are only counted (issue_count), so that a hostile
    /// stream of fake signatures cannot grow memory without bound.
    std::size_t max_recorded_issues = 1000;
  };

  ColossusStreamDecoder();
  explicit ColossusStreamDecoder(const Options& options);

  /// Appends `size` stream bytes. Call next() until it returns nothing before feeding more, or
  /// the buffer grows by every chunk. Throws Error(kInvalidArgument) after finish().
  void feed(const std::uint8_t* data, std::size_t size);
  void feed(const std::vector<std::uint8_t>& bytes) { feed(bytes.data(), bytes.size()); }

  /// The next complete message, or nothing until more bytes are fed. Records (or, without
  /// resynchronise, throws for) the issues it meets on the way.
  std::optional<ColossusMessage> next();

  /// Declares the end of the stream: the remaining complete messages stay available to next();
  /// skipped bytes still pending and a message cut off by the end are recorded (or thrown:
  /// kTruncated without resynchronise).
  void finish();

  /// Records a malformed payload found by a consumer that parsed `message` (the same policy as
  /// the decoder's own issues: throws Error(kFormat) without resynchronise).
  void record_malformed_payload(const ColossusMessage& message, const std::string& problem);

  const std::vector<StreamIssue>& issues() const { return issues_; }
  /// Issues found, including those beyond max_recorded_issues.
  std::uint64_t issue_count() const { return issue_count_; }
  /// [bytes] fed so far.
  std::uint64_t bytes_fed() const { return bytes_fed_; }
  /// [bytes] framed into messages or skipped so far (the rest waits in the buffer).
  std::uint64_t bytes_consumed() const { return bytes_consumed_; }
  /// [bytes] skipped or dropped because of issues.
  std::uint64_t bytes_skipped() const { return bytes_skipped_; }
  /// Messages framed so far.
  std::uint64_t messages() const { return messages_; }
  /// [bytes] held in the internal buffer.
  std::size_t buffered_bytes() const { return buffer_.size() - pos_; }
  bool finished() const { return finished_; }
  const Options& options() const { return options_; }

 private:
  std::uint64_t stream_offset_at(std::size_t index) const { return buffer_offset_ + index; }
  bool frame_one(ColossusMessage* out);
  void skip_garbage(std::size_t count);
  void close_garbage_run();
  void skip_bad_header(StreamIssueKind kind, const std::string& message);
  void record(StreamIssue issue, ErrorCode code);
  void compact();

  Options options_;
  std::vector<std::uint8_t> buffer_;
  std::size_t pos_ = 0;                // first unprocessed byte of buffer_
  std::uint64_t buffer_offset_ = 0;    // stream offset of buffer_[0]
  bool garbage_open_ = false;          // a run of skipped bytes not yet reported
  std::uint64_t garbage_start_ = 0;
  std::uint64_t garbage_length_ = 0;
  std::deque<ColossusMessage> ready_;  // framed by finish(), waiting for next()
  bool finished_ = false;
  std::vector<StreamIssue> issues_;
  std::uint64_t issue_count_ = 0;
  std::uint64_t bytes_fed_ = 0;
  std::uint64_t bytes_consumed_ = 0;
  std::uint64_t bytes_skipped_ = 0;
  std::uint64_t messages_ = 0;
};

inline ColossusStreamDecoder::ColossusStreamDecoder() : ColossusStreamDecoder(Options{}) {}

inline ColossusStreamDecoder::ColossusStreamDecoder(const Options& options) : options_(options) {}

inline void ColossusStreamDecoder::feed(const std::uint8_t* data, std::size_t size) {
  ensure(!finished_, ErrorCode::kInvalidArgument,
         "ColossusStreamDecoder::feed called after finish()");
  if (size == 0) return;
  compact();
  buffer_.insert(buffer_.end(), data, data + size);
  bytes_fed_ += size;
}

inline std::optional<ColossusMessage> ColossusStreamDecoder::next() {
  if (!ready_.empty()) {
    ColossusMessage m = std::move(ready_.front());
    ready_.pop_front();
    return m;
  }
  if (finished_) return std::nullopt;
  ColossusMessage m;
  const bool framed = frame_one(&m);
  compact();
  if (framed) return m;
  return std::nullopt;
}

inline void ColossusStreamDecoder::finish() {
  if (finished_) return;
  ColossusMessage m;
  while (frame_one(&m)) ready_.push_back(std::move(m));
  finished_ = true;  // feed() is refused from here on, even if the recording below throws
  const std::size_t left = buffer_.size() - pos_;
  close_garbage_run();
  if (left > 0) {
    const std::uint64_t at = stream_offset_at(pos_);
    std::string what;
    if (left >= kColossusHeaderBytes) {
      const std::uint8_t* h = buffer_.data() + pos_;
      const auto type = static_cast<ColossusMessageType>(h[17]);
      const std::uint64_t total = kColossusHeaderBytes + colossus_detail::load_u32_be(h + 18);
      what = "stream ends " + std::to_string(left) + " bytes into the " + std::to_string(total) +
             "-byte " + to_string(type) + " message (type " +
             std::to_string(static_cast<int>(type)) + ") that starts at stream byte " +
             std::to_string(at);
    } else {
      what = "stream ends " + std::to_string(left) +
             " bytes into a Colossus message header (22 bytes) that starts at stream byte " +
             std::to_string(at);
    }
    pos_ = buffer_.size();
    bytes_consumed_ += left;
    bytes_skipped_ += left;
    record(StreamIssue{at, StreamIssueKind::kTruncatedMessage, what, left}, ErrorCode::kTruncated);
  }
}

inline void ColossusStreamDecoder::record_malformed_payload(const ColossusMessage& message,
                                                            const std::string& problem) {
  record(StreamIssue{message.offset, StreamIssueKind::kMalformedPayload,
                     "malformed " + std::string(to_string(message.type)) + " payload of the " +
                         "message at stream byte " + std::to_string(message.offset) + ": " +
                         problem,
                     0},
         ErrorCode::kFormat);
}

inline bool ColossusStreamDecoder::frame_one(ColossusMessage* out) {
  const auto& sig = kColossusSignature;
  for (;;) {
    const std::size_t avail = buffer_.size() - pos_;
    if (avail == 0) return false;
    const std::uint8_t* begin = buffer_.data() + pos_;
    const std::uint8_t* end = begin + avail;
    const std::uint8_t* found = std::search(begin, end, sig.begin(), sig.end());
    if (found == end) {
      // No whole signature: keep the longest tail that could still become one.
      std::size_t keep = std::min<std::size_t>(avail, kColossusSignatureBytes - 1);
      while (keep > 0 && std::memcmp(end - keep, sig.data(), keep) != 0) --keep;
      skip_garbage(avail - keep);
      return false;
    }
    skip_garbage(static_cast<std::size_t>(found - begin));
    close_garbage_run();
    if (buffer_.size() - pos_ < kColossusHeaderBytes) return false;
    const std::uint8_t* h = buffer_.data() + pos_;
    const std::uint64_t at = stream_offset_at(pos_);
    const std::uint8_t version = h[16];
    const auto type = static_cast<ColossusMessageType>(h[17]);
    const std::uint32_t size = colossus_detail::load_u32_be(h + 18);
    if (version != kColossusVersion) {
      skip_bad_header(StreamIssueKind::kBadVersion,
                      "Colossus header at stream byte " + std::to_string(at) +
                          " has protocol version " + std::to_string(version) +
                          " (drtr reads version 1); skipped its signature and searched for the "
                          "next one");
      continue;
    }
    if (size > options_.max_payload_bytes) {
      skip_bad_header(StreamIssueKind::kOversizedPayload,
                      "Colossus header at stream byte " + std::to_string(at) + " (type " +
                          std::to_string(static_cast<int>(type)) + ") declares a payload of " +
                          std::to_string(size) + " bytes, more than the " +
                          std::to_string(options_.max_payload_bytes) +
                          "-byte limit; skipped its signature and searched for the next one");
      continue;
    }
    const std::size_t total = kColossusHeaderBytes + size;
    if (buffer_.size() - pos_ < total) return false;
    out->type = type;
    out->offset = at;
    out->payload.assign(h + kColossusHeaderBytes, h + total);
    pos_ += total;
    bytes_consumed_ += total;
    ++messages_;
    return true;
  }
}

inline void ColossusStreamDecoder::skip_garbage(std::size_t count) {
  if (count == 0) return;
  const std::uint64_t at = stream_offset_at(pos_);
  if (!options_.resynchronise) {
    const std::uint8_t b = buffer_[pos_];
    record(StreamIssue{at, StreamIssueKind::kGarbageSkipped,
                       "stream byte " + std::to_string(at) + " (value " + std::to_string(b) +
                           ") does not start a Colossus message (no signature 00 01 03 03 07 07 "
                           "0F 0F 1F 1F 3F 3F 7F 7F FE FE there)",
                       count},
           ErrorCode::kFormat);
  }
  if (!garbage_open_) {
    garbage_open_ = true;
    garbage_start_ = at;
    garbage_length_ = 0;
  }
  garbage_length_ += count;
  pos_ += count;
  bytes_consumed_ += count;
  bytes_skipped_ += count;
}

inline void ColossusStreamDecoder::close_garbage_run() {
  if (!garbage_open_) return;
  garbage_open_ = false;
  record(StreamIssue{garbage_start_, StreamIssueKind::kGarbageSkipped,
                     "skipped " + std::to_string(garbage_length_) +
                         " bytes without a Colossus signature at stream bytes " +
                         std::to_string(garbage_start_) + "-" +
                         std::to_string(garbage_start_ + garbage_length_ - 1),
                     garbage_length_},
         ErrorCode::kFormat);
}

inline void ColossusStreamDecoder::skip_bad_header(StreamIssueKind kind, const std::string& message) {
  const std::uint64_t at = stream_offset_at(pos_);
  // Resume the search one signature length on: the bytes after a bad header are garbage until
  // the next signature, and are reported as such.
  record(StreamIssue{at, kind, message, kColossusSignatureBytes}, ErrorCode::kFormat);
  pos_ += kColossusSignatureBytes;
  bytes_consumed_ += kColossusSignatureBytes;
  bytes_skipped_ += kColossusSignatureBytes;
}

inline void ColossusStreamDecoder::record(StreamIssue issue, ErrorCode code) {
  // Without resynchronise the decoder stays at the issue, so calling on repeats it: record once.
  const bool repeat = !options_.resynchronise && !issues_.empty() &&
                      issues_.back().offset == issue.offset && issues_.back().kind == issue.kind &&
                      issues_.back().message == issue.message;
  if (!repeat) ++issue_count_;
  if (!options_.resynchronise) {
    if (repeat) throw Error(code, issue.message);
    std::string message = issue.message;
    if (issues_.size() < options_.max_recorded_issues) issues_.push_back(std::move(issue));
    throw Error(code, message);
  }
  if (issues_.size() < options_.max_recorded_issues) issues_.push_back(std::move(issue));
}

inline void ColossusStreamDecoder::compact() {
  // Dropping the consumed prefix only once it is at least half the buffer keeps the cost of the
  // memmove amortised O(1) per byte.
  if (pos_ == 0) return;
  if (pos_ == buffer_.size()) {
    buffer_offset_ += pos_;
    buffer_.clear();
    pos_ = 0;
  } else if (pos_ >= buffer_.size() / 2) {
    buffer_offset_ += pos_;
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(pos_));
    pos_ = 0;
  }
}

}  // namespace drtr
