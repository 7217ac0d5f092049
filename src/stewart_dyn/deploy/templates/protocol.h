/* The controller <-> rig UDP packet (88 bytes, little-endian; README.md, "Packet").
 * Mirrors stewart_dyn/deploy/protocol.py. */
#ifndef SD_PROTOCOL_H
#define SD_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

#define SD_MAGIC 0x4E594453u /* the bytes "SDYN" */
#define SD_VERSION 1u
#define SD_PACKET_SIZE 88
#define SD_HELLO 1u
#define SD_READING 2u
#define SD_COMMAND 3u
#define SD_BYE 4u
#define SD_FLAG_INITIAL 1u
#define SD_FLAG_LOCKSTEP 2u
#define SD_FLAG_RAMP 4u

typedef struct {
  uint32_t kind, flags, seq, ack;
  int64_t t_send_ns, t_echo_ns;
  double values[6];
} sd_packet;

/* Datagrams accepted and rejected by reason (as protocol.Counters). */
typedef struct {
  long accepted, bad_length, bad_magic, bad_crc, bad_version, bad_kind, bad_value;
  long duplicate, reordered, lost, foreign;
} sd_counters;

/* One stream of sequence numbers from one peer. */
typedef struct {
  sd_counters counters;
  uint32_t expect_mask; /* bit (1 << kind) for every kind accepted */
  uint32_t last_seq;
  int have_last;
} sd_receiver;

uint32_t sd_crc32(const unsigned char *data, size_t n);
void sd_pack(const sd_packet *p, unsigned char out[SD_PACKET_SIZE]);
/* 1 and *p filled if the datagram is valid and new; -1 a valid repeat of the last one (its
 * seq); 0 otherwise. Rejections are counted in r->counters. */
int sd_accept(sd_receiver *r, const unsigned char *data, long n, sd_packet *p);
long sd_rejected(const sd_counters *c);

#endif
