/* bvh_io.c - the FILE* sink, format detection for bvh_read, and the
 * structural checks every reader applies to the tree it decoded.
 *
 * The readers live in bvh_io_read_json.c and bvh_io_bin.c; the three files
 * share the prototypes of bvh_io_internal.h. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "aabb.h"
#include "bvh_io.h"
#include "bvh_io_internal.h"
#include "err.h"


int bvh_write_file_fn(void *ctx, const void *data, size_t len)
{
    if (len == 0)
        return 0;
    return fwrite(data, 1, len, (FILE *)ctx) == len ? 0 : 1;
}

int bvh_read(const void *data, size_t len, bvh_t *out, double offset[3], char *err,
             size_t errlen)
{
    const unsigned char *p = data;
    if (!out)
        return bvh_seterr(err, errlen, BVH_EINVAL, "bvh_read: no output tree");
    memset(out, 0, sizeof *out);
    out->root = BVH_NONE;
    if (!p && len)
        return bvh_seterr(err, errlen, BVH_EINVAL, "bvh_read: no data");
    if (len == 0)
        return bvh_seterr(err, errlen, BVH_EINVAL, "byte 0: empty input (not a BVH)");
    /* The binary magic starts with 'B'; JSON starts with '{' after white space. */
    if (p[0] == 'B')
        return bvh_io_read_binary(p, len, out, offset, err, errlen);
    return bvh_io_read_json(p, len, out, offset, err, errlen);
}

/* Checks a decoded tree whose nodes have left/right/count set (right =
 * BVH_NONE in leaves) and rebuilds the parent links: root and children in
 * range, every node reached exactly once from the root (no cycle, no shared
 * child, none unreachable), leaf ranges inside tris and together covering
 * every entry exactly once, tris a permutation of 0..ntris-1, boxes finite
 * with lo <= hi, and each inner box containing its children's boxes. (That a
 * leaf's box contains its triangles needs the mesh: bvh_validate.) */
int bvh_io_check_write(const bvh_t *t, const double **offset, bvh_write_fn fn, const char *who,
                       char *err, size_t errlen)
{
    static const double zero[3] = {0, 0, 0};
    if (!t || !fn)
        return bvh_seterr(err, errlen, BVH_EINVAL, "%s: no tree or no sink", who);
    if (t->nnodes == 0 || t->root >= t->nnodes || !t->nodes || (t->ntris && !t->tris))
        return bvh_seterr(err, errlen, BVH_EINVAL, "cannot write an empty tree (root %u of %u nodes)",
                          t->root, t->nnodes);
    if (!*offset)
        *offset = zero;
    for (int k = 0; k < 3; k++)
        if (!isfinite((*offset)[k]))
            return bvh_seterr(err, errlen, BVH_EINVAL, "offset[%d] is not finite", k);
    return 0;
}

int bvh_io_check(bvh_t *t, char *err, size_t errlen)
{
    uint32_t nn = t->nnodes, nt = t->ntris;
    if (nn == 0)
        return bvh_seterr(err, errlen, BVH_EINVAL, "tree has no nodes");
    if (t->root >= nn)
        return bvh_seterr(err, errlen, BVH_EINVAL, "root %u out of range (%u nodes)", t->root, nn);
    for (uint32_t i = 0; i < nn; i++) {
        bvh_node *n = &t->nodes[i];
        n->parent = BVH_NONE;
        for (int k = 0; k < 3; k++) {
            if (!isfinite(n->lo[k]) || !isfinite(n->hi[k]))
                return bvh_seterr(err, errlen, BVH_EINVAL, "node %u: box is not finite", i);
            if (!(n->lo[k] <= n->hi[k]))
                return bvh_seterr(err, errlen, BVH_EINVAL, "node %u: box has lo > hi on axis %d", i,
                                  k);
        }
    }

    int rc = BVH_OK;
    unsigned char *seen = calloc(nn, 1);
    unsigned char *covered = calloc(nt ? nt : 1, 1);
    uint32_t *stack = malloc((size_t)nn * sizeof *stack);
    if (!seen || !covered || !stack) {
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory checking a tree of %u nodes", nn);
        goto out;
    }

    /* Each node is pushed at most once (marked when pushed), so the stack
     * never holds more than nn entries. */
    uint32_t sp = 0, visited = 1, ncovered = 0;
    stack[sp++] = t->root;
    seen[t->root] = 1;
    while (sp) {
        uint32_t i = stack[--sp];
        bvh_node *n = &t->nodes[i];
        if (n->count) {
            if (n->left >= nt || n->count > nt - n->left) {
                rc = bvh_seterr(err, errlen, BVH_EINVAL,
                                "leaf %u: range first %u count %u exceeds %u triangle entries", i,
                                n->left, n->count, nt);
                goto out;
            }
            for (uint32_t k = n->left; k < n->left + n->count; k++) {
                if (covered[k]) {
                    rc = bvh_seterr(err, errlen, BVH_EINVAL,
                                    "leaf %u: tris entry %u is in another leaf's range too", i, k);
                    goto out;
                }
                covered[k] = 1;
            }
            ncovered += n->count;
            continue;
        }
        uint32_t c[2] = {n->left, n->right};
        for (int k = 0; k < 2; k++) {
            if (c[k] >= nn) {
                rc = bvh_seterr(err, errlen, BVH_EINVAL, "node %u: child %u out of range (%u nodes)",
                                i, c[k], nn);
                goto out;
            }
            if (seen[c[k]]) {
                rc = bvh_seterr(err, errlen, BVH_EINVAL,
                                "node %u: child %u reached twice (cycle or shared child)", i, c[k]);
                goto out;
            }
            if (!aabb_contains(n->lo, n->hi, t->nodes[c[k]].lo, t->nodes[c[k]].hi)) {
                rc = bvh_seterr(err, errlen, BVH_EINVAL, "node %u: box does not contain child %u",
                                i, c[k]);
                goto out;
            }
            seen[c[k]] = 1;
            visited++;
            t->nodes[c[k]].parent = i;
            stack[sp++] = c[k];
        }
    }
    if (visited != nn) {
        rc = bvh_seterr(err, errlen, BVH_EINVAL, "%u of %u nodes unreachable from the root",
                        nn - visited, nn);
        goto out;
    }
    if (ncovered != nt) {
        rc = bvh_seterr(err, errlen, BVH_EINVAL, "leaves cover %u of %u tris entries", ncovered, nt);
        goto out;
    }
    /* tris a permutation: reuse `covered` as the seen-set of triangle ids. */
    memset(covered, 0, nt ? nt : 1);
    for (uint32_t k = 0; k < nt; k++) {
        uint32_t id = t->tris[k];
        if (id >= nt) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL, "tris entry %u: triangle id %u out of range (%u)",
                            k, id, nt);
            goto out;
        }
        if (covered[id]) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL, "tris entry %u: triangle id %u appears twice",
                            k, id);
            goto out;
        }
        covered[id] = 1;
    }
out:
    free(seen);
    free(covered);
    free(stack);
    return rc;
}
