/* bvh_io_json.c - writes a BVH as the streamed JSON form of bvh_io.h.
 *
 * Constant extra memory: everything goes through json_out's 4 KiB buffer,
 * node by node, in slot order. */
#include <math.h>
#include <string.h>

#include "bvh_io.h"
#include "bvh_io_internal.h"
#include "err.h"
#include "json_out.h"

static int box_finite(const bvh_node *n)
{
    for (int k = 0; k < 3; k++)
        if (!isfinite(n->lo[k]) || !isfinite(n->hi[k]))
            return 0;
    return 1;
}

static void write_vec3f(json_out *j, const char *key, const float v[3])
{
    json_key(j, key);
    json_arr_begin(j);
    json_float(j, v[0]);
    json_float(j, v[1]);
    json_float(j, v[2]);
    json_arr_end(j);
}

int bvh_write_json(const bvh_t *t, const double offset[3], bvh_write_fn fn, void *ctx,
                   char *err, size_t errlen)
{
    int rc = bvh_io_check_write(t, &offset, fn, "bvh_write_json", err, errlen);
    if (rc)
        return rc;

    json_out j;
    json_init(&j, fn, ctx, 0);
    json_obj_begin(&j);
    json_key(&j, "format");
    json_str(&j, "bvhopt-bvh");
    json_key(&j, "version");
    json_int(&j, 1);
    json_key(&j, "offset");
    json_arr_begin(&j);
    for (int k = 0; k < 3; k++)
        json_num(&j, offset[k]);
    json_arr_end(&j);
    json_key(&j, "triangles");
    json_uint(&j, t->ntris);
    json_key(&j, "root");
    json_uint(&j, t->root);
    json_key(&j, "node_count");
    json_uint(&j, t->nnodes);

    json_key(&j, "nodes");
    json_arr_begin(&j);
    for (uint32_t i = 0; i < t->nnodes && !j.error; i++) {
        const bvh_node *n = &t->nodes[i];
        if (!box_finite(n))
            return bvh_seterr(err, errlen, BVH_EINVAL, "node %u has a non-finite box", i);
        json_obj_begin(&j);
        write_vec3f(&j, "lo", n->lo);
        write_vec3f(&j, "hi", n->hi);
        if (bvh_is_leaf(n)) {
            json_key(&j, "first");
            json_uint(&j, n->left);
            json_key(&j, "count");
            json_uint(&j, n->count);
        } else {
            json_key(&j, "children");
            json_arr_begin(&j);
            json_uint(&j, n->left);
            json_uint(&j, n->right);
            json_arr_end(&j);
        }
        json_obj_end(&j);
    }
    json_arr_end(&j);

    json_key(&j, "tris");
    json_arr_begin(&j);
    for (uint32_t i = 0; i < t->ntris && !j.error; i++)
        json_uint(&j, t->tris[i]);
    json_arr_end(&j);
    json_obj_end(&j);
    if (json_finish(&j) != 0 || fn(ctx, "\n", 1) != 0)
        return bvh_seterr(err, errlen, BVH_EIO, "writing the BVH as JSON failed");
    return BVH_OK;
}
