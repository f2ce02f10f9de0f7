/* match_config.c: parsing and validation of the config's `matching` section. */
#include "match_config.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "xstr.h"

typedef struct {
    const char *file;
    char **errmsg;
    int (*stim)(const void *, const char *);
    const void *ctx;
} P;

static int fail(P *p, const char *key, const char *what)
{
    set_err(p->errmsg, "%s: matching.%s: %s", p->file, key, what);
    return -1;
}

static int is_comment(const char *k) { return k[0] == '/' && k[1] == '/'; }

static int valid_id(const char *s)
{
    size_t n = strlen(s);
    if (n < 1 || n > 64)
        return 0;
    for (; *s; s++)
        if (!((*s >= 'a' && *s <= 'z') || (*s >= 'A' && *s <= 'Z') || (*s >= '0' && *s <= '9') ||
              *s == '.' || *s == '_' || *s == '-'))
            return 0;
    return 1;
}

const char *match_condition_name(MatchCondition c)
{
    return c == MATCH_GRID_SLIDERS ? "grid_sliders" : c == MATCH_SLIDERS ? "sliders" : "?";
}

/* A point: a stimulus id (string) or an array of finite numbers. */
static int parse_point(P *p, const char *key, json_t *v, MatchPoint *out)
{
    out->stimulus = -1;
    out->point = NULL;
    out->dims = 0;
    if (json_is_string(v)) {
        const char *id = json_string_value(v);
        int idx = strlen(id) == json_string_length(v) ? p->stim(p->ctx, id) : -1;
        if (idx < 0)
            return fail(p, key, "is not the id of a listed stimulus");
        out->stimulus = idx;
        return 0;
    }
    size_t n = json_array_size(v);
    if (!json_is_array(v) || n < 1 || n > MATCH_MAX_DIMS)
        return fail(p, key, "must be a stimulus id or an array of 1-64 coordinates");
    out->point = calloc(n, sizeof *out->point);
    if (!out->point)
        return fail(p, key, "out of memory");
    for (size_t i = 0; i < n; i++) {
        json_t *x = json_array_get(v, i);
        if (!json_is_number(x) || !isfinite(json_number_value(x)))
            return fail(p, key, "coordinates must be finite numbers");
        out->point[i] = json_number_value(x);
    }
    out->dims = (int)n;
    return 0;
}

static int parse_task(P *p, const char *key, json_t *t, MatchTask *out, int need_id)
{
    char k[96];
    if (!json_is_object(t))
        return fail(p, key, "must be an object {id, prompt, start, target}");
    const char *name;
    json_t *v;
    out->start.stimulus = out->target.stimulus = -1;
    int have_target = 0;
    json_object_foreach(t, name, v) {
        if (is_comment(name))
            continue;
        snprintf(k, sizeof k, "%s.%s", key, name);
        if (!strcmp(name, "id") || !strcmp(name, "prompt")) {
            if (!json_is_string(v) || strlen(json_string_value(v)) != json_string_length(v))
                return fail(p, k, "must be a string");
            const char *s = json_string_value(v);
            if (!strcmp(name, "id") && !valid_id(s))
                return fail(p, k, "must be 1-64 characters of [A-Za-z0-9._-]");
            if (!strcmp(name, "prompt") && strlen(s) > 1000)
                return fail(p, k, "must be at most 1000 characters");
            char **dst = !strcmp(name, "id") ? &out->id : &out->prompt;
            free(*dst);
            if (!(*dst = xstrdup(s)))
                return fail(p, k, "out of memory");
        } else if (!strcmp(name, "start")) {
            if (parse_point(p, k, v, &out->start) < 0)
                return -1;
        } else if (!strcmp(name, "target")) {
            if (parse_point(p, k, v, &out->target) < 0)
                return -1;
            have_target = 1;
        } else {
            return fail(p, k, "unknown key (expected id, prompt, start, target)");
        }
    }
    if (!have_target)
        return fail(p, key, "missing key 'target'");
    if (!out->id) {
        if (need_id)
            return fail(p, key, "missing key 'id'");
        out->id = xstrdup("training");
    }
    if (!out->prompt)
        out->prompt = xstrdup("Edit your material until it matches the target.");
    if (!out->id || !out->prompt)
        return fail(p, key, "out of memory");
    return 0;
}

static void task_clear(MatchTask *t)
{
    free(t->id);
    free(t->prompt);
    free(t->start.point);
    free(t->target.point);
}

void match_config_free(MatchConfig *mc)
{
    if (!mc)
        return;
    task_clear(&mc->training);
    for (int i = 0; i < mc->n_tasks; i++)
        task_clear(&mc->tasks[i]);
    free(mc->tasks);
    free(mc);
}

int match_config_point_dims(const MatchConfig *mc)
{
    const MatchTask *all[MATCH_MAX_TASKS + 1];
    int n = 0;
    all[n++] = &mc->training;
    for (int i = 0; i < mc->n_tasks; i++)
        all[n++] = &mc->tasks[i];
    for (int i = 0; i < n; i++) {
        if (all[i]->start.dims)
            return all[i]->start.dims;
        if (all[i]->target.dims)
            return all[i]->target.dims;
    }
    return 0;
}

static int check_dims(P *p, MatchConfig *mc)
{
    int d = match_config_point_dims(mc);
    char k[64];
    for (int i = -1; i < mc->n_tasks; i++) {
        const MatchTask *t = i < 0 ? &mc->training : &mc->tasks[i];
        if (i < 0)
            snprintf(k, sizeof k, "training");
        else
            snprintf(k, sizeof k, "tasks[%d]", i);
        if ((t->start.dims && t->start.dims != d) || (t->target.dims && t->target.dims != d)) {
            char what[96];
            snprintf(what, sizeof what, "every explicit point must have the same %d coordinates", d);
            return fail(p, k, what);
        }
    }
    return 0;
}

MatchConfig *match_config_parse(json_t *m, const char *file,
                                int (*stimulus_index)(const void *ctx, const char *id),
                                const void *ctx, char **errmsg)
{
    P p = {file, errmsg, stimulus_index, ctx};
    MatchConfig *mc = calloc(1, sizeof *mc);
    if (!mc) {
        set_err(errmsg, "%s: out of memory", file);
        return NULL;
    }
    mc->intro_min_ms = 20000;
    mc->image_size = 128;
    mc->conditions[0] = MATCH_GRID_SLIDERS;
    mc->conditions[1] = MATCH_SLIDERS;
    mc->n_conditions = 2;
    mc->training.start.stimulus = mc->training.target.stimulus = -1;
    int have_tasks = 0, have_training = 0;
    if (!json_is_object(m)) {
        fail(&p, "", "must be an object {conditions, training, tasks, ...}");
        goto fail;
    }
    const char *key;
    json_t *v;
    json_object_foreach(m, key, v) {
        if (is_comment(key))
            continue;
        if (!strcmp(key, "conditions")) {
            size_t n = json_array_size(v);
            if (!json_is_array(v) || n < 1 || n > 2) {
                fail(&p, key, "must be a list of 1-2 of \"grid_sliders\", \"sliders\"");
                goto fail;
            }
            mc->n_conditions = 0;
            for (size_t i = 0; i < n; i++) {
                const char *s = json_string_value(json_array_get(v, i));
                MatchCondition c;
                if (s && !strcmp(s, "grid_sliders"))
                    c = MATCH_GRID_SLIDERS;
                else if (s && !strcmp(s, "sliders"))
                    c = MATCH_SLIDERS;
                else if (s && (!strcmp(s, "ggx") || !strcmp(s, "physical"))) {
                    fail(&p, key, "interface (2), physical GGX navigation, is not available: "
                                  "triad has no GGX renderer (see config/README.md)");
                    goto fail;
                } else {
                    fail(&p, key, "each must be \"grid_sliders\" or \"sliders\"");
                    goto fail;
                }
                for (int j = 0; j < mc->n_conditions; j++)
                    if (mc->conditions[j] == c) {
                        fail(&p, key, "lists a condition twice");
                        goto fail;
                    }
                mc->conditions[mc->n_conditions++] = c;
            }
        } else if (!strcmp(key, "training")) {
            if (parse_task(&p, key, v, &mc->training, 0) < 0)
                goto fail;
            have_training = 1;
        } else if (!strcmp(key, "tasks")) {
            size_t n = json_array_size(v);
            if (!json_is_array(v) || n < 1 || n > MATCH_MAX_TASKS) {
                fail(&p, key, "must be an array of 1-32 tasks");
                goto fail;
            }
            mc->tasks = calloc(n, sizeof *mc->tasks);
            if (!mc->tasks) {
                fail(&p, key, "out of memory");
                goto fail;
            }
            for (size_t i = 0; i < n; i++) {
                char k[32];
                snprintf(k, sizeof k, "tasks[%zu]", i);
                mc->n_tasks = (int)i + 1;
                if (parse_task(&p, k, json_array_get(v, i), &mc->tasks[i], 1) < 0)
                    goto fail;
                for (size_t j = 0; j < i; j++)
                    if (!strcmp(mc->tasks[j].id, mc->tasks[i].id)) {
                        snprintf(k, sizeof k, "tasks[%zu].id", i);
                        fail(&p, k, "duplicate task id");
                        goto fail;
                    }
            }
            have_tasks = 1;
        } else if (!strcmp(key, "intro_min_ms") || !strcmp(key, "image_size")) {
            int is_intro = !strcmp(key, "intro_min_ms");
            json_int_t lo = is_intro ? 0 : 16, hi = is_intro ? 600000 : 512;
            if (!json_is_integer(v) || json_integer_value(v) < lo || json_integer_value(v) > hi) {
                fail(&p, key, is_intro ? "must be an integer in [0, 600000]"
                                       : "must be an integer in [16, 512]");
                goto fail;
            }
            *(is_intro ? &mc->intro_min_ms : &mc->image_size) = (int)json_integer_value(v);
        } else {
            fail(&p, key, "unknown key (expected conditions, training, tasks, intro_min_ms, "
                          "image_size)");
            goto fail;
        }
    }
    if (!have_tasks) {
        fail(&p, "tasks", "missing (required)");
        goto fail;
    }
    if (!have_training) {
        fail(&p, "training", "missing (required: the paper's training trial)");
        goto fail;
    }
    if (check_dims(&p, mc) < 0)
        goto fail;
    return mc;
fail:
    match_config_free(mc);
    return NULL;
}
