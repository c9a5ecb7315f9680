// Records declared once. A record's fields are one X-macro list,
// HG_<RECORD>_FIELDS(F, H), of F(type, name, count) (the fields Python writes
// and reads: its NumPy dtype is made of them, bindings/records.cpp) and
// H(type, name, count) (padding, and fields only the core fills). The struct
// is that list expanded by HG_RECORD_MEMBER, so layout and struct cannot differ.
// HG_RECORD_STRUCT(Name, FIELDS) makes such a struct with a visitor over its F
// fields, visit_fields(v): v(name, offset, (T*)nullptr, count) for each, for
// records the bindings reach only through their type (the light payloads).
#pragma once
#include <cstddef>

namespace hg {

template <class T, int N> struct RecordField { using type = T[N]; };
template <class T> struct RecordField<T, 1> { using type = T; };
template <class T, int N> using record_field_t = typename RecordField<T, N>::type;

}  // namespace hg

#define HG_RECORD_MEMBER(T, name, n) ::hg::record_field_t<T, n> name;
#define HG_RECORD_VISIT(T, name, n) v(#name, offsetof(Self, name), (T*)nullptr, (size_t)(n));
#define HG_RECORD_SKIP(T, name, n)
#define HG_RECORD_STRUCT(Name, FIELDS)                        \
    struct Name {                                             \
        FIELDS(HG_RECORD_MEMBER, HG_RECORD_MEMBER)            \
        template <class V> static void visit_fields(V&& v) {  \
            using Self = Name;                                \
            FIELDS(HG_RECORD_VISIT, HG_RECORD_SKIP)           \
        }                                                     \
    }
