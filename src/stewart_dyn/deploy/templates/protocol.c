/* The controller <-> rig UDP packet: encoding, CRC-32 and validation (README.md, "Packet"). */
#include "protocol.h"

#include <math.h>
#include <string.h>

uint32_t sd_crc32(const unsigned char *data, size_t n) {
  /* CRC-32 of IEEE 802.3 (zlib.crc32): reflected polynomial 0xEDB88320, bitwise */
  uint32_t crc = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) {
    crc ^= data[i];
    for (int b = 0; b < 8; ++b) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return crc ^ 0xFFFFFFFFu;
}

static void put_u(unsigned char *out, uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out[i] = (unsigned char)(v >> (8 * i));
}

static uint64_t get_u(const unsigned char *in, int bytes) {
  uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= (uint64_t)in[i] << (8 * i);
  return v;
}

void sd_pack(const sd_packet *p, unsigned char out[SD_PACKET_SIZE]) {
  put_u(out, SD_MAGIC, 4);
  put_u(out + 4, SD_VERSION, 2);
  put_u(out + 6, p->kind, 2);
  put_u(out + 8, p->flags, 4);
  put_u(out + 12, p->seq, 4);
  put_u(out + 16, p->ack, 4);
  put_u(out + 20, (uint64_t)p->t_send_ns, 8);
  put_u(out + 28, (uint64_t)p->t_echo_ns, 8);
  for (int j = 0; j < 6; ++j) {
    uint64_t bits;
    memcpy(&bits, &p->values[j], 8);
    put_u(out + 36 + 8 * j, bits, 8);
  }
  put_u(out + 84, sd_crc32(out, 84), 4);
}

int sd_accept(sd_receiver *r, const unsigned char *data, long n, sd_packet *p) {
  sd_counters *c = &r->counters;
  if (n != SD_PACKET_SIZE) { c->bad_length++; return 0; }
  if (get_u(data, 4) != SD_MAGIC) { c->bad_magic++; return 0; }
  if (get_u(data + 84, 4) != sd_crc32(data, 84)) { c->bad_crc++; return 0; }
  if (get_u(data + 4, 2) != SD_VERSION) { c->bad_version++; return 0; }
  p->kind = (uint32_t)get_u(data + 6, 2);
  p->flags = (uint32_t)get_u(data + 8, 4);
  p->seq = (uint32_t)get_u(data + 12, 4);
  p->ack = (uint32_t)get_u(data + 16, 4);
  p->t_send_ns = (int64_t)get_u(data + 20, 8);
  p->t_echo_ns = (int64_t)get_u(data + 28, 8);
  for (int j = 0; j < 6; ++j) {
    uint64_t bits = get_u(data + 36 + 8 * j, 8);
    memcpy(&p->values[j], &bits, 8);
    if (!isfinite(p->values[j])) { c->bad_value++; return 0; }
  }
  if (p->kind > 31u || !(r->expect_mask & (1u << p->kind))) { c->bad_kind++; return 0; }
  if (r->have_last) {
    if (p->seq == r->last_seq) { c->duplicate++; return -1; }
    if (p->seq < r->last_seq) { c->reordered++; return 0; }
    c->lost += (long)(p->seq - r->last_seq - 1u);
  }
  r->last_seq = p->seq;
  r->have_last = 1;
  c->accepted++;
  return 1;
}

long sd_rejected(const sd_counters *c) {
  return c->bad_length + c->bad_magic + c->bad_crc + c->bad_version + c->bad_kind + c->bad_value +
         c->duplicate + c->reordered + c->foreign;
}
