/* build_drive.c - the depth-first loop every top-down builder runs
 * (build_drive, build_internal.h): a task stack instead of recursion, nodes
 * numbered in depth-first order (a node, then its whole left subtree, then
 * its right subtree), parent and child links, leaves, and the final
 * triangle order. The builder only decides how one range splits. */
#include <string.h>

#include "build_internal.h"
#include "err.h"

int build_drive(const build_driver *d, char *err, size_t errlen)
{
    /* locals: the node stores below could otherwise alias *d */
    bvh_t *t = d->t;
    build_ref *const refs = d->refs;
    const int small = d->small;
    const build_split_fn split = d->split;
    void *const ctx = d->ctx;
    const uint32_t n = t->ntris;
    build_stack st;
    build_stack_init(&st, sizeof(build_task));
    int rc = BVH_OK;
    build_task task;
    memset(&task, 0, sizeof task);
    task.b = 0;
    task.e = n;
    task.parent = BVH_NONE;
    build_range_bounds(refs, 0, n, task.lo, task.hi, d->cent ? task.clo : NULL,
                       d->cent ? task.chi : NULL);
    build_task *slot = build_stack_push(&st);
    if (!slot)
        goto oom;
    *slot = task;
    t->nnodes = 0;
    while (build_stack_pop(&st, &task)) {
        /* a right child: its node is opened only now, after the whole left
         * subtree of its parent */
        uint32_t ni = build_node_open(t, task.parent);
        for (;;) {
            if (small && task.e - task.b <= BUILD_SMALL) {
                build_small(t, d->cfg, refs, task.b, task.e, ni, task.lo, task.hi);
                break;
            }
            build_node_box(t, ni, task.lo, task.hi);
            build_task L, R;
            if (!split(ctx, &task, &L, &R)) {
                build_node_leaf(t, ni, task.b, task.e - task.b);
                break;
            }
            /* R waits on the stack; L is built next, in this loop */
            R.parent = ni;
            slot = build_stack_push(&st);
            if (!slot)
                goto oom;
            *slot = R;
            ni = build_node_descend(t, ni);
            task = L;
        }
    }
    for (uint32_t i = 0; i < n; i++)
        t->tris[i] = build_ref_id(&refs[i]);
    goto out;
oom:
    rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for the build stack");
out:
    build_stack_free(&st);
    return rc;
}
