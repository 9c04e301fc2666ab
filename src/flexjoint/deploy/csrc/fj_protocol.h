/* fj_protocol.h -- flexjoint's robot protocol over UDP (docs/deploy.md, "The robot protocol").
 *
 * Every datagram: a 32-byte header, then `n` little-endian doubles per vector.
 *   magic  u32  0x544a4c46 ("FLJT")
 *   version u16 1
 *   type   u16  FJP_HELLO | FJP_STATE | FJP_COMMAND | FJP_STOP
 *   seq    u32  STATE: the robot's sample number (0, 1, 2, ...); COMMAND: the STATE seq it answers;
 *               HELLO/STOP: the sender's packet counter
 *   n      u16  joints
 *   code   u16  STOP: the reason (FJP_STOP_*); else 0
 *   t      f64  STATE: the robot's sample time [s]; COMMAND: the controller's t (the answered sample's time); HELLO: the period [s]
 *   check  u32  FNV-1a 32 of the whole datagram with this field set to 0
 *   pad    u32  0
 * payload:  STATE   theta[n] [rad], tau[n] [Nm]        (2n doubles)
 *           COMMAND u[n] [Nm]                          (n doubles)
 *           HELLO, STOP: none
 * A datagram of another size, magic, version, n or checksum is malformed: counted and dropped.
 */
#ifndef FJ_PROTOCOL_H
#define FJ_PROTOCOL_H
#include <stdint.h>
#include <string.h>

#define FJP_MAGIC 0x544a4c46u
#define FJP_VERSION 1
#define FJP_HELLO 1
#define FJP_STATE 2
#define FJP_COMMAND 3
#define FJP_STOP 4
#define FJP_STOP_DONE 1     /* the runner finished its --duration */
#define FJP_STOP_TRIP 2     /* the runner tripped (k consecutive losses) */
#define FJP_STOP_ERROR 3    /* the controller returned an error */
#define FJP_HDR 32

typedef struct {
    uint32_t magic;
    uint16_t version, type;
    uint32_t seq;
    uint16_t n, code;
    double t;
    uint32_t check, pad;
} fjp_header;

static inline uint32_t fjp_fnv1a(const unsigned char *p, size_t len) {
    uint32_t h = 2166136261u;
    for (size_t i = 0; i < len; i++) { h ^= p[i]; h *= 16777619u; }
    return h;
}

static inline size_t fjp_payload_doubles(int type, int n) {
    return type == FJP_STATE ? 2 * (size_t)n : type == FJP_COMMAND ? (size_t)n : 0;
}

/* write a datagram into buf (size >= FJP_HDR + 16 n); returns its length */
static inline size_t fjp_pack(unsigned char *buf, int type, uint32_t seq, int n, int code, double t,
                              const double *a, const double *b) {
    fjp_header h = {FJP_MAGIC, FJP_VERSION, (uint16_t)type, seq, (uint16_t)n, (uint16_t)code, t, 0, 0};
    memcpy(buf, &h, sizeof h);
    size_t off = FJP_HDR;
    if (type == FJP_STATE || type == FJP_COMMAND) { memcpy(buf + off, a, 8 * (size_t)n); off += 8 * (size_t)n; }
    if (type == FJP_STATE) { memcpy(buf + off, b, 8 * (size_t)n); off += 8 * (size_t)n; }
    uint32_t c = fjp_fnv1a(buf, off);
    memcpy(buf + 24, &c, 4);
    return off;
}

/* check a received datagram; returns 0 and fills *h if well-formed for n joints, else -1 */
static inline int fjp_parse(const unsigned char *buf, size_t len, int n, fjp_header *h) {
    if (len < FJP_HDR) return -1;
    memcpy(h, buf, sizeof *h);
    if (h->magic != FJP_MAGIC || h->version != FJP_VERSION || h->n != n) return -1;
    if (h->type < FJP_HELLO || h->type > FJP_STOP) return -1;
    if (len != FJP_HDR + 8 * fjp_payload_doubles(h->type, n)) return -1;
    unsigned char tmp[FJP_HDR];
    memcpy(tmp, buf, FJP_HDR);
    memset(tmp + 24, 0, 4);
    uint32_t c = fjp_fnv1a(tmp, FJP_HDR);
    /* continue the hash over the payload */
    for (size_t i = FJP_HDR; i < len; i++) { c ^= buf[i]; c *= 16777619u; }
    return c == h->check ? 0 : -1;
}
#endif
