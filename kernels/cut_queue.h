/* The cut queue of the light-tree kernels (lightcuts.cl, stochastic.cl; needs -D MAX_CUT):
 * the cut's inner nodes live in slots (tree reference, per-lane val); a bucket queue keyed
 * by max over lanes of val * w orders their refinement. Buckets are quarter octaves of the
 * key (float exponent and two mantissa bits): push and pop are O(1) and branch-light; one
 * bucket's nodes come out in any order (only the cost depends on the order, never the
 * stopping rules). */
#ifndef MANYLIGHTS_CUT_QUEUE_H
#define MANYLIGHTS_CUT_QUEUE_H

#include "lighttree.h"

#ifndef MAX_CUT
#error "cut_queue.h needs -D MAX_CUT (the queue's capacity)"
#endif
#define N_BUCKETS 512
#define BUCKET_BIAS 252 /* bucket 0: keys below 2^-64; bucket N_BUCKETS - 1: 2^64 and up */

ML_INLINE int bucket_of(real key)
{
    return clamp((as_int((float)key) >> 21) - BUCKET_BIAS, 0, N_BUCKETS - 1);
}

/* Upper edge of bucket b's keys. */
ML_INLINE real bucket_top(int b) { return (real)as_float((b + BUCKET_BIAS + 1) << 21); }

typedef struct {
    int head[N_BUCKETS];
    int next[MAX_CUT];
    int ref[MAX_CUT];
    realv val[MAX_CUT];
    int free_slot[MAX_CUT];
    int n_free, n_slots, size, top;
} queue_t;

ML_INLINE void queue_init(queue_t *q)
{
    for (int b = 0; b < N_BUCKETS; ++b)
        q->head[b] = -1;
    q->n_free = q->n_slots = q->size = q->top = 0;
}

ML_INLINE void queue_link(queue_t *q, int slot, real key)
{
    int b = bucket_of(key);
    q->next[slot] = q->head[b];
    q->head[b] = slot;
    q->top = max(q->top, b);
}

ML_INLINE void queue_push(queue_t *q, int r, realv v, real key)
{
    int slot = q->n_free > 0 ? q->free_slot[--q->n_free] : q->n_slots++;
    q->ref[slot] = r;
    q->val[slot] = v;
    q->size++;
    queue_link(q, slot, key);
}

/* The slot of a node of the highest non-empty bucket (the queue must not be empty). */
ML_INLINE int queue_peek(queue_t *q)
{
    while (q->head[q->top] < 0)
        q->top--;
    return q->head[q->top];
}

ML_INLINE void queue_pop(queue_t *q, int slot)
{
    q->head[q->top] = q->next[slot];
    q->ref[slot] = -1;
    q->free_slot[q->n_free++] = slot;
    q->size--;
}

/* Re-key every node with lane weights w. */
ML_INLINE void queue_rekey(queue_t *q, realv w)
{
    int n_free = q->n_free, n_slots = q->n_slots, size = q->size;
    queue_init(q);
    q->n_free = n_free;
    q->n_slots = n_slots;
    q->size = size;
    for (int s = 0; s < q->n_slots; ++s)
        if (q->ref[s] >= 0)
            queue_link(q, s, hmax(q->val[s] * w));
}

#endif
