/* ratelimit.c: open-addressing table of fixed windows. */
#include "ratelimit.h"

#include <pthread.h>
#include <stdlib.h>
#include <stdio.h>
#include <string.h>

#define SLOTS (1u << 14)
#define PROBE 16
#define KEY_MAX 64

typedef struct {
    char key[KEY_MAX]; /* "" = empty */
    int64_t opened;    /* window start, ms */
    int count;
} Slot;

struct RateLimit {
    pthread_mutex_t mu;
    int limit;
    int64_t window;
    Slot *slots; /* SLOTS, or NULL when limit is 0 */
};

static uint32_t hash(const char *s)
{
    uint32_t h = 2166136261u; /* FNV-1a */
    for (; *s; s++)
        h = (h ^ (unsigned char)*s) * 16777619u;
    return h;
}

RateLimit *ratelimit_new(int limit, int64_t window_ms)
{
    RateLimit *rl = calloc(1, sizeof *rl);
    if (!rl)
        return NULL;
    rl->limit = limit;
    rl->window = window_ms > 0 ? window_ms : 1;
    if (limit > 0 && !(rl->slots = calloc(SLOTS, sizeof *rl->slots))) {
        free(rl);
        return NULL;
    }
    pthread_mutex_init(&rl->mu, NULL);
    return rl;
}

void ratelimit_free(RateLimit *rl)
{
    if (!rl)
        return;
    pthread_mutex_destroy(&rl->mu);
    free(rl->slots);
    free(rl);
}

/* The key's live slot, or with create a fresh one (evicting if need be);
 * NULL when absent and !create. Under mu. */
static Slot *find(RateLimit *rl, const char *key, int64_t now, int create)
{
    char k[KEY_MAX];
    snprintf(k, sizeof k, "%s", key);
    uint32_t h = hash(k);
    Slot *free_slot = NULL, *oldest = NULL;
    for (uint32_t i = 0; i < PROBE; i++) {
        Slot *s = &rl->slots[(h + i) & (SLOTS - 1)];
        int live = s->key[0] && now - s->opened < rl->window;
        if (s->key[0] && !strcmp(s->key, k)) {
            if (live)
                return s;
            if (!create)
                return NULL;
            s->opened = now; /* its window is over: a new one */
            s->count = 0;
            return s;
        }
        if (!live && !free_slot)
            free_slot = s;
        /* a key over its limit is never evicted: a flood of new keys must not
         * lift a lock-out */
        if (live && s->count < rl->limit && (!oldest || s->opened < oldest->opened))
            oldest = s;
    }
    if (!create)
        return NULL;
    Slot *s = free_slot ? free_slot : oldest;
    if (!s)
        return NULL; /* every slot of the probe holds a key over its limit */
    snprintf(s->key, sizeof s->key, "%s", k);
    s->opened = now;
    s->count = 0;
    return s;
}

static int retry_s(const RateLimit *rl, const Slot *s, int64_t now)
{
    int64_t left = s->opened + rl->window - now;
    int r = (int)((left + 999) / 1000);
    return r < 1 ? 1 : r;
}

int ratelimit_hit(RateLimit *rl, const char *key, int64_t now_ms, int *retry_after_s, int *count)
{
    if (rl->limit <= 0) {
        if (count)
            *count = 0;
        return 1;
    }
    pthread_mutex_lock(&rl->mu);
    Slot *s = find(rl, key, now_ms, 1);
    int ok = !s || s->count < rl->limit; /* no room: allowed, not counted */
    if (s && ok)
        s->count++;
    else if (s && retry_after_s)
        *retry_after_s = retry_s(rl, s, now_ms);
    if (count)
        *count = s ? s->count : 0;
    pthread_mutex_unlock(&rl->mu);
    return ok;
}

int ratelimit_blocked(RateLimit *rl, const char *key, int64_t now_ms, int *retry_after_s)
{
    if (rl->limit <= 0)
        return 0;
    pthread_mutex_lock(&rl->mu);
    Slot *s = find(rl, key, now_ms, 0);
    int blocked = s && s->count >= rl->limit;
    if (blocked && retry_after_s)
        *retry_after_s = retry_s(rl, s, now_ms);
    pthread_mutex_unlock(&rl->mu);
    return blocked;
}

void ratelimit_refund(RateLimit *rl, const char *key)
{
    if (rl->limit <= 0)
        return;
    pthread_mutex_lock(&rl->mu);
    char k[KEY_MAX];
    snprintf(k, sizeof k, "%s", key);
    uint32_t h = hash(k);
    for (uint32_t i = 0; i < PROBE; i++) {
        Slot *s = &rl->slots[(h + i) & (SLOTS - 1)];
        if (s->key[0] && !strcmp(s->key, k)) {
            if (s->count > 0)
                s->count--;
            break;
        }
    }
    pthread_mutex_unlock(&rl->mu);
}
