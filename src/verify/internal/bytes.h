// Values as raw bytes, for the strings the ranks of a job exchange (core/cluster.h): a gathered
// double is the computed one, bit for bit, which a decimal text form would not guarantee.  Both
// ends run the same binary on the same kind of machine (docs/sweep.md § Verify on several ranks).
#pragma once

#include <cstring>
#include <string>
#include <type_traits>
#include <utility>

#include "core/error.h"

namespace rcvs::verify::internal {

template <class T>
void PutBytes(std::string* s, const T& v) {
  static_assert(std::is_trivially_copyable_v<T>);
  s->append(reinterpret_cast<const char*>(&v), sizeof v);
}

inline void PutString(std::string* s, const std::string& v) {
  PutBytes(s, v.size());
  s->append(v);
}

/// Every coefficient of an Eigen matrix, in storage order.
template <class M>
void PutMatrix(std::string* s, const M& m) {
  for (int i = 0; i < m.size(); ++i) PutBytes(s, m.data()[i]);
}

/// Reads back what the Put functions wrote, in the same order; a read past the end throws
/// RunError naming `what` (a rank sent less than it should have).
class ByteReader {
 public:
  ByteReader(const std::string& s, std::string what) : s_(s), what_(std::move(what)) {}
  template <class T>
  T Get() {
    static_assert(std::is_trivially_copyable_v<T>);
    T v;
    Need(sizeof v);
    std::memcpy(&v, s_.data() + at_, sizeof v);
    at_ += sizeof v;
    return v;
  }
  std::string GetString() {
    const size_t n = Get<size_t>();
    Need(n);
    std::string v = s_.substr(at_, n);
    at_ += n;
    return v;
  }
  template <class M>
  void GetMatrix(M* m) {
    for (int i = 0; i < m->size(); ++i) m->data()[i] = Get<typename M::Scalar>();
  }
  bool done() const { return at_ == s_.size(); }

 private:
  void Need(size_t n) const {
    if (n > s_.size() - at_) throw RunError(what_ + " is truncated");
  }
  const std::string& s_;
  std::string what_;
  size_t at_ = 0;
};

}  // namespace rcvs::verify::internal
