/* bvh_io_bin.c - the compact binary BVH form of bvh_io.h: writer and reader.
 *
 * Encoded byte by byte (little-endian whatever the host), through a 4 KiB
 * buffer on the writer's stack. The reader checks the header and that the
 * length matches the counts before allocating anything, so a lying header
 * cannot make it allocate more than the input implies. */
#include <math.h>
#include <string.h>

#include "bvh_io.h"
#include "bvh_io_internal.h"
#include "err.h"

#define BIN_HEADER 64u
#define BIN_NODE 36u
#define BIN_LEAF_B 0xFFFFFFFFu

static const unsigned char bin_magic[8] = {'B', 'V', 'H', 'O', 'P', 'T', 'B', 0};

static void put_u32(unsigned char *b, uint32_t v)
{
    b[0] = (unsigned char)v;
    b[1] = (unsigned char)(v >> 8);
    b[2] = (unsigned char)(v >> 16);
    b[3] = (unsigned char)(v >> 24);
}

static void put_f32(unsigned char *b, float f)
{
    uint32_t v;
    memcpy(&v, &f, sizeof v);
    put_u32(b, v);
}

static void put_f64(unsigned char *b, double d)
{
    uint64_t v;
    memcpy(&v, &d, sizeof v);
    put_u32(b, (uint32_t)v);
    put_u32(b + 4, (uint32_t)(v >> 32));
}

static uint32_t get_u32(const unsigned char *b)
{
    return (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

static float get_f32(const unsigned char *b)
{
    uint32_t v = get_u32(b);
    float f;
    memcpy(&f, &v, sizeof f);
    return f;
}

static double get_f64(const unsigned char *b)
{
    uint64_t v = (uint64_t)get_u32(b) | (uint64_t)get_u32(b + 4) << 32;
    double d;
    memcpy(&d, &v, sizeof d);
    return d;
}

int bvh_write_binary(const bvh_t *t, const double offset[3], bvh_write_fn fn, void *ctx,
                     char *err, size_t errlen)
{
    int rc = bvh_io_check_write(t, &offset, fn, "bvh_write_binary", err, errlen);
    if (rc)
        return rc;

    unsigned char buf[4096];
    memset(buf, 0, BIN_HEADER);
    memcpy(buf, bin_magic, sizeof bin_magic);
    put_u32(buf + 8, 1);
    put_u32(buf + 12, 0x01020304u);
    put_u32(buf + 16, t->nnodes);
    put_u32(buf + 20, t->ntris);
    put_u32(buf + 24, t->root);
    for (int k = 0; k < 3; k++)
        put_f64(buf + 32 + 8 * k, offset[k]);
    size_t used = BIN_HEADER;

    for (uint32_t i = 0; i < t->nnodes; i++) {
        if (used + BIN_NODE > sizeof buf) {
            if (fn(ctx, buf, used) != 0)
                goto fail;
            used = 0;
        }
        const bvh_node *n = &t->nodes[i];
        unsigned char *b = buf + used;
        for (int k = 0; k < 3; k++)
            if (!isfinite(n->lo[k]) || !isfinite(n->hi[k]))
                return bvh_seterr(err, errlen, BVH_EINVAL, "node %u has a non-finite box", i);
        for (int k = 0; k < 3; k++) {
            put_f32(b + 4 * k, n->lo[k]);
            put_f32(b + 12 + 4 * k, n->hi[k]);
        }
        int leaf = bvh_is_leaf(n);
        put_u32(b + 24, n->left);
        put_u32(b + 28, leaf ? BIN_LEAF_B : n->right);
        put_u32(b + 32, n->count);
        used += BIN_NODE;
    }
    for (uint32_t i = 0; i < t->ntris; i++) {
        if (used + 4 > sizeof buf) {
            if (fn(ctx, buf, used) != 0)
                goto fail;
            used = 0;
        }
        put_u32(buf + used, t->tris[i]);
        used += 4;
    }
    if (used && fn(ctx, buf, used) != 0)
        goto fail;
    return BVH_OK;
fail:
    return bvh_seterr(err, errlen, BVH_EIO, "writing the binary BVH failed");
}

int bvh_io_read_binary(const unsigned char *p, size_t len, bvh_t *out, double offset[3],
                       char *err, size_t errlen)
{
    memset(out, 0, sizeof *out);
    out->root = BVH_NONE;
    for (size_t i = 0; i < sizeof bin_magic; i++) {
        if (i >= len)
            return bvh_seterr(err, errlen, BVH_EINVAL, "byte %zu: truncated binary header", i);
        if (p[i] != bin_magic[i])
            return bvh_seterr(err, errlen, BVH_EINVAL, "byte %zu: bad magic (not a binary BVH)", i);
    }
    if (len < BIN_HEADER)
        return bvh_seterr(err, errlen, BVH_EINVAL,
                          "byte %zu: truncated binary header (%u bytes needed)", len, BIN_HEADER);
    uint32_t version = get_u32(p + 8), tag = get_u32(p + 12);
    if (tag != 0x01020304u)
        return bvh_seterr(err, errlen, BVH_EINVAL, "byte 12: bad endian tag 0x%08x", tag);
    if (version != 1)
        return bvh_seterr(err, errlen, BVH_EINVAL, "byte 8: unsupported version %u", version);
    uint32_t nnodes = get_u32(p + 16), ntris = get_u32(p + 20), root = get_u32(p + 24);
    if (get_u32(p + 28) != 0 || get_u32(p + 56) != 0 || get_u32(p + 60) != 0)
        return bvh_seterr(err, errlen, BVH_EINVAL, "byte %d: reserved field is not zero",
                          get_u32(p + 28) != 0 ? 28 : get_u32(p + 56) != 0 ? 56 : 60);
    double off[3];
    for (int k = 0; k < 3; k++) {
        off[k] = get_f64(p + 32 + 8 * k);
        if (!isfinite(off[k]))
            return bvh_seterr(err, errlen, BVH_EINVAL, "byte %d: offset is not finite", 32 + 8 * k);
    }
    if (nnodes == 0)
        return bvh_seterr(err, errlen, BVH_EINVAL, "byte 16: node count is 0");
    uint64_t want = (uint64_t)BIN_HEADER + (uint64_t)nnodes * BIN_NODE + (uint64_t)ntris * 4;
    if ((uint64_t)len != want)
        return bvh_seterr(err, errlen, BVH_EINVAL,
                          "%s: %zu bytes, but %u nodes and %u triangles need %llu",
                          len < want ? "truncated" : "trailing bytes", len, nnodes, ntris,
                          (unsigned long long)want);

    int rc = bvh_init(out, nnodes, ntris, err, errlen);
    if (rc) {
        memset(out, 0, sizeof *out);
        out->root = BVH_NONE;
        return rc;
    }
    out->nnodes = nnodes;
    out->root = root;
    const unsigned char *b = p + BIN_HEADER;
    for (uint32_t i = 0; i < nnodes; i++, b += BIN_NODE) {
        bvh_node *n = &out->nodes[i];
        for (int k = 0; k < 3; k++) {
            n->lo[k] = get_f32(b + 4 * k);
            n->hi[k] = get_f32(b + 12 + 4 * k);
        }
        uint32_t a = get_u32(b + 24), c = get_u32(b + 28), count = get_u32(b + 32);
        size_t at = (size_t)(b - p);
        if (count == 0 && c == BIN_LEAF_B) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL,
                            "byte %zu: node %u has count 0 (inner) but no second child", at + 28, i);
            goto fail;
        }
        if (count != 0 && c != BIN_LEAF_B) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL,
                            "byte %zu: leaf node %u has 0x%08x instead of 0xFFFFFFFF", at + 28, i, c);
            goto fail;
        }
        n->parent = BVH_NONE;
        n->left = a;
        n->right = count ? BVH_NONE : c;
        n->count = count;
    }
    for (uint32_t i = 0; i < ntris; i++, b += 4)
        out->tris[i] = get_u32(b);
    rc = bvh_io_check(out, err, errlen);
    if (rc)
        goto fail;
    if (offset)
        memcpy(offset, off, sizeof off);
    return BVH_OK;
fail:
    bvh_free(out);
    return rc;
}
