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
 * packs); lanes where trace_tri_hit would take its double-precision
 * fallback go through trace_tri_hit_double (trace_pack_offer), lane by lane
 * and only those. Returns 1 when any_hit and a triangle was accepted. */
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
        /* The fallback's bound B per lane (trace_tri.h), with
         * trace_tri_hit's operations (max is exact, so its order does not
         * matter; |x| of the negated coordinates is trace_tri_hit's). A lane
         * can be accepted only when no two edge functions have opposite
         * signs beyond B: min(max(U, V, W), -min(U, V, W)) <= B, which holds
         * for every lane inside (then it is <= 0) and for every lane whose
         * edges' signs B leaves in doubt; unused lanes (NaN vertices) fail
         * it. Most packs end here. */
        const PT_V sgn = V(set1)(-0.0f);
        PT_V A = V(max)(V(max)(V(max)(V(andnot)(sgn, ax), V(andnot)(sgn, ay)),
                               V(max)(V(andnot)(sgn, bx), V(andnot)(sgn, by))),
                        V(max)(V(andnot)(sgn, cx), V(andnot)(sgn, cy)));
        PT_V Z = V(max)(V(max)(V(andnot)(sgn, az0), V(andnot)(sgn, bz0)), V(andnot)(sgn, cz0));
        PT_V ea = V(add)(A, V(mul)(V(set1)(TRACE_TRI_EZ), Z));
        PT_V B = V(mul)(V(mul)(V(add)(ea, Z), ea), V(set1)(TRACE_TRI_EK));
        PT_V emin = V(min)(ew, V(min)(eu, ev)), emax = V(max)(ew, V(max)(eu, ev));
        PT_M cand = V(le)(V(min)(emax, V(xor)(emin, sgn)), B);
        if (!M(bits)(cand))
            continue;
        /* The candidates: a lane with an edge function within B goes to
         * trace_tri_hit_double (near); the others are inside (one sign, det
         * not 0) and then take t from float unless its bound says otherwise
         * (trace_tri_t_unsure's operations: unsure lanes go to double too). */
        PT_V emn = V(min)(V(min)(V(andnot)(sgn, eu), V(andnot)(sgn, ev)), V(andnot)(sgn, ew));
        PT_M near = M(and)(cand, V(le)(emn, B));
        PT_V det = V(add)(V(add)(eu, ev), ew);
        PT_M inside = M(andnot)(near, M(and)(M(or)(V(ge)(emin, zero), V(le)(emax, zero)),
                                             V(neq)(det, zero)));
        PT_V za = V(mul)(k->nsz, az0), zb = V(mul)(k->nsz, bz0), zc = V(mul)(k->nsz, cz0);
        PT_V T = V(add)(V(add)(V(mul)(eu, za), V(mul)(ev, zb)), V(mul)(ew, zc));
        PT_V rcp = V(div)(one, det);
        PT_V t = V(mul)(T, rcp);
        PT_V S = V(add)(V(add)(V(andnot)(sgn, V(sub)(za, t)), V(andnot)(sgn, V(sub)(zb, t))),
                        V(andnot)(sgn, V(sub)(zc, t)));
        PT_V zm = V(max)(V(max)(V(andnot)(sgn, za), V(andnot)(sgn, zb)), V(andnot)(sgn, zc));
        PT_V err = V(add)(V(mul)(V(mul)(B, S), V(andnot)(sgn, rcp)),
                          V(mul)(zm, V(set1)(TRACE_TRI_ET)));
        PT_V tmax = V(set1)(s->tmax);
        PT_M unsure = M(and)(M(and)(V(ge)(t, V(xor)(err, sgn)), V(le)(t, V(add)(tmax, err))),
                             M(or)(V(gt)(err, V(mul)(V(set1)(TRACE_TRI_TAU), V(andnot)(sgn, t))),
                                   V(le)(V(andnot)(sgn, V(sub)(t, tmax)), err)));
        unsure = M(and)(inside, unsure);
        PT_M ok = M(andnot)(unsure, M(and)(inside, M(and)(V(ge)(t, zero),
                                                          V(le)(t, V(set1)(b->t)))));
        unsigned bits = (unsigned)M(bits)(ok);
        unsigned zbits = (unsigned)M(bits)(M(or)(near, unsure));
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
