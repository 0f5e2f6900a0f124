/* trace_collapse.h - internal to the tracer: the wide trees of the traversal
 * layout (trace.h), collapsed from its binary one (trace_collapse.c). */
#ifndef BVH_TRACE_COLLAPSE_H
#define BVH_TRACE_COLLAPSE_H

#include <stddef.h>

#include "trace.h"

/* Builds tb's width-wide tree (4: n4, p4, root4_*, depth4; 8: n8, p8,
 * root8_*, depth8) from its binary nodes and stored triangles. swapped[i]
 * says binary inner node i holds the tree's right child in slot 0 (the wide
 * trees keep the tree's own child order). greedy != 0: the greedy collapse
 * (TRACE_LAYOUT_GREEDY), else the cost-optimal one under model (NULL: the
 * default of trace.h). Wide nodes are laid out
 * depth first, every node after its parent. Returns 0 or an error (what was
 * allocated stays in tb for trace_bvh_free). */
int trace_collapse_wide(trace_bvh *tb, const unsigned char *swapped, int width, int greedy,
                        const trace_wide_model *model, char *err, size_t errlen);

#endif
