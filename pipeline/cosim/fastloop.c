/* The master's fixed-step hot path (pipeline/cosim/fastloop.py): the instants of a single-rate
 * run of FMI 2 units, in C, with the semantics of Master._evaluate, Master._apply_arrivals and
 * the stepping loop of Master._run (pipeline/cosim/master.py), which it replaces for a chunk of
 * instants at a time. The plan (segments, lines, buffers) is Python's; this file only walks it.
 *
 * At each instant t_k = t0 + k h:
 *   for each segment, in the plan's order: set the unit's inputs first when its outputs depend on
 *   them and something arrived; get the outputs (into the master's outputs array); a non-finite
 *   value is a fault; latency-0 lines write into their receiver's input buffer; delayed lines
 *   queue the values (arrival at t_k + L, L a whole number of periods here);
 *   the guards (|y| <= bound) over the outputs array;
 *   the outputs array is copied into row k of `rows` (what the observers receive);
 *   unless k is the last instant: each unit takes what arrived, is given its inputs when they
 *   changed, and steps over [t_k, t_k + h].
 * It returns at the first fault (the caller rebuilds the error from what this reports) or after
 * the chunk; a wall-clock limit is checked after each instant's steps.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>
#include <time.h>

/* the FMI 2 function types, the tables (Unit, Seg, Copy, Line, Guard, Loop: the plan as Python lays it
 * out) and Outcome (what a call did), and the FAULT_ codes: generated from fastloop.py's ctypes
 * declarations into the build folder, so that both sides read one layout */
#include "fastloop_structs.h"

/* sizeof of each struct, in fastloop.py STRUCTS order: checked by Python at load */
int64_t mocosim_fastloop_sizeof(int64_t which) {
  const int64_t n = (int64_t)(sizeof(MOCOSIM_FASTLOOP_SIZES) / sizeof(MOCOSIM_FASTLOOP_SIZES[0]));
  return which >= 0 && which < n ? MOCOSIM_FASTLOOP_SIZES[which] : -1;
}

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Master._apply_arrivals: what arrived by t into unit i's buffer; 1 when it must be set. */
static int apply_arrivals(Loop *L, int64_t i, int64_t t) {
  Unit *u = &L->units[i];
  int unsent = L->unsent[i];
  int changed = unsent || L->dirty[i];
  for (int64_t a = 0; a < u->n_delayed_in; ++a) {
    Line *ln = &L->lines[u->delayed_in[a]];
    int arrived = (int)ln->fresh;
    ln->fresh = 0;
    while (ln->count && ln->arrive[ln->head] <= t) {
      memcpy(ln->current, ln->ring + ln->head * ln->m, (size_t)ln->m * sizeof(double));
      ln->has_current = 1;
      ln->head = (ln->head + 1) % ln->cap;
      ln->count -= 1;
      arrived = 1;
    }
    if (arrived || (unsent && ln->has_current)) {
      for (int64_t j = 0; j < ln->m; ++j) u->set_val[ln->dst_slots[j]] = ln->current[j];
      changed = 1;
    }
  }
  L->unsent[i] = L->dirty[i] = 0;
  return changed;
}

static int push(Line *ln, int64_t t) {
  if (ln->count == ln->cap) return 0;  /* sized for a run of this system: never, but never overrun */
  int64_t at = (ln->head + ln->count) % ln->cap;
  double *v = ln->ring + at * ln->m;
  for (int64_t j = 0; j < ln->m; ++j) v[j] = ln->src[ln->src_idx[j]];
  if (!ln->has_current && ln->first) {
    memcpy(ln->current, v, (size_t)ln->m * sizeof(double));
    ln->has_current = 1;
    ln->fresh = 1;
  }
  ln->arrive[at] = t + ln->latency;
  ln->sent[at] = t;
  ln->count += 1;
  return 1;
}

static int fault(Outcome *o, int64_t k, int64_t kind, int64_t which, int64_t status) {
  o->k = k;
  o->kind = kind;
  o->which = which;
  o->status = status;
  return (int)kind;
}

/* Instants k_from .. k_to - 1 (k_to <= K + 1); rows: (k_to - k_from) x n_out. */
int mocosim_fastloop_run(Loop *L, int64_t k_from, int64_t k_to, double *rows, Outcome *o) {
  o->rows = 0;
  o->kind = 0;
  for (int64_t k = k_from; k < k_to; ++k) {
    const int64_t t = L->t0 + k * L->h;
    o->k = k;
    for (int64_t s = 0; s < L->nS; ++s) {
      Seg *g = &L->segs[s];
      Unit *u = &L->units[g->unit];
      if (g->must_set && apply_arrivals(L, g->unit, t) && u->set_n) {
        int st = u->set(u->comp, u->set_vr, (size_t)u->set_n, u->set_val);
        if (st > 1) return fault(o, k, FAULT_SET_BEFORE_GET, s, st);
      }
      if (g->n) {
        int st = g->get(u->comp, g->vr, (size_t)g->n, g->val);
        if (st > 1) return fault(o, k, FAULT_GET, s, st);
      }
      for (int64_t j = 0; j < g->n; ++j)
        if (!isfinite(g->val[j])) return fault(o, k, FAULT_NON_FINITE, s, 0);
      for (int64_t c = 0; c < g->n_copies; ++c) {
        const Copy *cp = &L->copies[g->copies[c]];
        for (int64_t j = 0; j < cp->m; ++j) cp->dst[cp->dst_slots[j]] = cp->src[cp->src_slots[j]];
      }
      for (int64_t r = 0; r < g->n_recv; ++r) L->dirty[g->recv[r]] = 1;
      for (int64_t d = 0; d < g->n_lines; ++d)
        if (!push(&L->lines[g->lines[d]], t)) return fault(o, k, FAULT_QUEUE, s, 0);
      L->stamps[s] = t;
    }
    for (int64_t q = 0; q < L->nG; ++q) {
      const Guard *gd = &L->guards[q];
      for (int64_t j = gd->start; j < gd->stop; ++j)
        if (L->outputs[j] > gd->bound || L->outputs[j] < -gd->bound) return fault(o, k, FAULT_GUARD, q, 0);
    }
    memcpy(rows + (k - k_from) * L->n_out, L->outputs, (size_t)L->n_out * sizeof(double));
    o->rows += 1;
    if (k == L->K) return 0;
    const double ts = (double)t * 1e-9;
    for (int64_t i = 0; i < L->nU; ++i) {
      Unit *u = &L->units[i];
      if ((u->n_delayed_in || L->unsent[i] || L->dirty[i]) && apply_arrivals(L, i, t) && u->set_n) {
        int st = u->set(u->comp, u->set_vr, (size_t)u->set_n, u->set_val);
        if (st > 1) return fault(o, k, FAULT_SET, i, st);
      }
      int st = u->step(u->comp, ts, u->h_s, 1);
      if (st > 1) return fault(o, k, FAULT_STEP, i, st);
    }
    o->steps = k + 1;
    if (L->wall_limit >= 0 && now_s() - L->wall0 > L->wall_limit) return fault(o, k, FAULT_WALL, 0, 0);
  }
  return 0;
}
