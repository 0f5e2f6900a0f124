/* trace_packtest.h - internal to the tracer: the watertight test of a pack
 * of triangles, lane by lane the operations of trace_tri_hit (trace_tri.h)
 * in the same order, so it accepts the same triangles with bit-identical t,
 * u, v. Written once and included twice (C has no templates): by
 * trace_pack4.h for four lanes (SSE2 or the portable emulation) and by
 * trace_wide8.c for eight (AVX2). The includer defines
 *   PT_LANES           4 or 8
 *   PT_PACK            the pack type (trace_tri4, trace_tri8)
 *   PT_CONSTS, PT_INIT the names of the per-ray constants type and its set-up
 *                      (with PT_CONSTS_GIVEN: a type the includer defined, with
 *                      at least the fields below, and no PT_INIT)
 *   PT_OWN_BOX         optional: (f, t, k) -> the lanes whose own boxes pass
 *                      (replaces the generic own-box test below)
 *   PT_LEAF            the name of the leaf test
 *   PT_FN              the functions' storage class and attributes
 *   PT_V, PT_M         the vector and mask types
 *   V(op), M(op)       the vector and mask operations by name (sub, mul, max,
 *                      min, ...: see trace_pack4.h; max/min keep SSE's NaN
 *                      semantics: max(cand, acc) = cand > acc ? cand : acc)
 * and this file #undefs the PT_ names (not V and M) at its end. */

#ifndef PT_CONSTS_GIVEN
/* Per-ray broadcast constants of the pack test. */
typedef struct PT_CONSTS {
    PT_V ox, oy, oz, sx, sy, nsz; /* nsz = -sz */
    unsigned fx, fy, fz; /* float offsets of axes kx, ky, kz in a vertex of a pack */
} PT_CONSTS;

PT_FN void PT_INIT(PT_CONSTS *k, const trace_rs *s)
{
    k->ox = V(set1)(s->okx);
    k->oy = V(set1)(s->oky);
    k->oz = V(set1)(s->okz);
    k->sx = V(set1)(s->sx);
    k->sy = V(set1)(s->sy);
    k->nsz = V(set1)(-s->sz);
    k->fx = PT_LANES * s->kx;
    k->fy = PT_LANES * s->ky;
    k->fz = PT_LANES * s->kz;
}
#endif

/* Tests the cnt triangles of the packs from packs[first] (ceil(cnt / lanes)
 * packs); lanes where an edge function is exactly 0 go through
 * trace_tri_hit itself (for its double-precision recomputation). Returns 1
 * when any_hit and a triangle was accepted. */
PT_FN int PT_LEAF(const PT_PACK *packs, const trace_rs *s, const PT_CONSTS *k, uint32_t first,
                  uint32_t cnt, trace_best *b, int any_hit, trace_counters *c)
{
    const PT_V zero = V(set1)(0.0f), one = V(set1)(1.0f);
    const unsigned vs = 3 * PT_LANES; /* floats per vertex of a pack */
    const PT_PACK *q = packs + first, *const end = q + (cnt + (PT_LANES - 1)) / PT_LANES;
    for (uint32_t left = cnt; q < end; q++, left -= PT_LANES) {
        const float *f = &q->v[0][0][0];
        if (c) {
            c->tris += left < PT_LANES ? left : PT_LANES;
            c->packs++;
        }
        /* The vertices relative to the origin, negated: o - v is exactly
         * -(v - o) and lets the load be the subtraction's memory operand.
         * The sheared coordinates below are then exactly negated too, the
         * edge functions (products of two of them) exactly trace_tri_hit's,
         * and T is trace_tri_hit's with nsz = -sz. */
        PT_V ax0 = V(sub)(k->ox, V(load)(f + k->fx)), ay0 = V(sub)(k->oy, V(load)(f + k->fy));
        PT_V az0 = V(sub)(k->oz, V(load)(f + k->fz));
        PT_V bx0 = V(sub)(k->ox, V(load)(f + vs + k->fx));
        PT_V by0 = V(sub)(k->oy, V(load)(f + vs + k->fy));
        PT_V bz0 = V(sub)(k->oz, V(load)(f + vs + k->fz));
        PT_V cx0 = V(sub)(k->ox, V(load)(f + 2 * vs + k->fx));
        PT_V cy0 = V(sub)(k->oy, V(load)(f + 2 * vs + k->fy));
        PT_V cz0 = V(sub)(k->oz, V(load)(f + 2 * vs + k->fz));
        PT_V ax = V(sub)(ax0, V(mul)(k->sx, az0)), ay = V(sub)(ay0, V(mul)(k->sy, az0));
        PT_V bx = V(sub)(bx0, V(mul)(k->sx, bz0)), by = V(sub)(by0, V(mul)(k->sy, bz0));
        PT_V cx = V(sub)(cx0, V(mul)(k->sx, cz0)), cy = V(sub)(cy0, V(mul)(k->sy, cz0));
        PT_V eu = V(sub)(V(mul)(cx, by), V(mul)(cy, bx));
        PT_V ev = V(sub)(V(mul)(ax, cy), V(mul)(ay, cx));
        PT_V ew = V(sub)(V(mul)(bx, ay), V(mul)(by, ax));
        /* A lane can be accepted only when an edge function is exactly 0
         * (zeq: then retested by trace_tri_hit, which recomputes all three
         * in double) or when no two have opposite signs: min >= 0 or
         * max <= 0. For a lane without a zero that is trace_tri_hit's test
         * (one sign, not all zero); a NaN lane has a NaN t and is rejected
         * below; unused lanes (NaN vertices) fail both. Most packs end here. */
        PT_M zeq = M(or)(M(or)(V(eq)(eu, zero), V(eq)(ev, zero)), V(eq)(ew, zero));
        PT_V emin = V(min)(ew, V(min)(eu, ev)), emax = V(max)(ew, V(max)(eu, ev));
        PT_M inside = M(or)(V(ge)(emin, zero), V(le)(emax, zero));
        if (!M(bits)(M(or)(inside, zeq)))
            continue;
        unsigned zbits = (unsigned)M(bits)(zeq);
        PT_V det = V(add)(V(add)(eu, ev), ew);
        PT_V T = V(add)(V(add)(V(mul)(eu, V(mul)(k->nsz, az0)), V(mul)(ev, V(mul)(k->nsz, bz0))),
                        V(mul)(ew, V(mul)(k->nsz, cz0)));
        PT_V rcp = V(div)(one, det);
        PT_V t = V(mul)(T, rcp);
        PT_M ok = M(and)(M(and)(inside, V(neq)(det, zero)),
                         M(and)(V(ge)(t, zero), V(le)(t, V(set1)(b->t))));
        unsigned bits = (unsigned)M(bits)(ok) & ~zbits;
        zbits &= left >= PT_LANES ? (1u << PT_LANES) - 1u : (1u << left) - 1u;
        if (!bits && !zbits)
            continue;
        if (bits) {
            /* The accepted lanes' own boxes, slab-tested at t * TRACE_CULL
             * (trace_common.h) with trace_tri_box_hit's operations lane by
             * lane: the box's min/max in its order, trace_slab's chains
             * (or the includer's PT_OWN_BOX(f, t, k), the same values). */
#ifdef PT_OWN_BOX
            bits &= PT_OWN_BOX(f, t, k);
#else
            PT_V lo[3], hi[3];
            for (unsigned a = 0; a < 3; a++) {
                PT_V q0 = V(load)(f + a * PT_LANES), q1 = V(load)(f + vs + a * PT_LANES);
                PT_V q2 = V(load)(f + 2 * vs + a * PT_LANES);
                lo[a] = V(min)(q2, V(min)(q0, q1));
                hi[a] = V(max)(q2, V(max)(q0, q1));
            }
            PT_V tc = V(mul)(V(add)(t, zero), V(set1)(TRACE_CULL)); /* -0 -> +0, as offered */
            PT_V tn = zero, tf = tc;
            for (unsigned a = 0; a < 3; a++) {
                PT_V o = V(set1)(s->o[a]);
                PT_V tna = V(mul)(V(sub)(s->neg[a] ? hi[a] : lo[a], o), V(set1)(s->inv[a]));
                PT_V tfa = V(mul)(V(sub)(s->neg[a] ? lo[a] : hi[a], o), V(set1)(s->invf[a]));
                tn = V(max)(tna, tn);
                tf = V(min)(tfa, tf);
            }
            bits &= (unsigned)M(bits)(V(le)(tn, tf));
#endif
            if (!bits && !zbits)
                continue;
        }
        float ts[PT_LANES], us[PT_LANES], ws[PT_LANES];
        V(store)(ts, t);
        V(store)(us, V(mul)(ev, rcp));
        V(store)(ws, V(mul)(ew, rcp));
        if (trace_pack_offer(s, f, q->id, PT_LANES, bits, zbits, ts, us, ws, b, any_hit))
            return 1;
    }
    return 0;
}

#undef PT_LANES
#undef PT_PACK
#undef PT_CONSTS
#undef PT_CONSTS_GIVEN
#undef PT_OWN_BOX
#undef PT_INIT
#undef PT_LEAF
#undef PT_FN
#undef PT_V
#undef PT_M
