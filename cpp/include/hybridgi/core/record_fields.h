// Records declared once. A record's fields are one X-macro list,
// HG_<RECORD>_FIELDS(F, H), of F(type, name, count) (the fields Python writes
// and reads: its NumPy dtype is made of them, bindings/records.cpp) and
// H(type, name, count) (padding, and fields only the core fills). The struct
// is that list expanded by HG_RECORD_MEMBER, so layout and struct cannot differ.
#pragma once

namespace hg {

template <class T, int N> struct RecordField { using type = T[N]; };
template <class T> struct RecordField<T, 1> { using type = T; };
template <class T, int N> using record_field_t = typename RecordField<T, N>::type;

}  // namespace hg

#define HG_RECORD_MEMBER(T, name, n) ::hg::record_field_t<T, n> name;
