/* config.c: table-driven loading and validation of the experiment config.
 *
 * Scalar keys are rows of `fields` (section, name, type, bounds, default,
 * target). The two lists (stimuli, training) have their own parsers. Defaults
 * are those of config/example.json and the paper (§4). */
#include "config.h"

#include <jansson.h>
#include <limits.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "client_addr.h"
#include "match_config.h"
#include "util.h"

typedef enum { T_STR, T_INT, T_BOOL, T_NUM, T_I64 } FieldType;

enum { F_REQUIRED = 1, F_PATH = 2, F_NONEMPTY = 4 };

typedef struct {
    const char *section; /* "" = top level, else the sub-object's key */
    const char *key;
    FieldType type;
    double min, max;     /* bounds of numbers (inclusive) */
    const char *def_str; /* default of T_STR */
    double def_num;      /* default of numbers and bools */
    size_t offset;       /* into Config */
    int flags;
    const char *choices; /* T_STR: "a|b|c" or NULL for any string */
} Field;

#define OFF(f) offsetof(Config, f)
static const Field fields[] = {
    {"", "name", T_STR, 0, 0, "triad", 0, OFF(name), F_NONEMPTY, NULL},
    {"", "database", T_STR, 0, 0, NULL, 0, OFF(database), F_REQUIRED | F_PATH | F_NONEMPTY, NULL},
    {"", "admin_token_env", T_STR, 0, 0, "TRIAD_ADMIN_TOKEN", 0, OFF(admin_token_env), F_NONEMPTY, NULL},
    {"", "static_dir", T_STR, 0, 0, NULL, 0, OFF(static_dir), F_REQUIRED | F_PATH | F_NONEMPTY, NULL},
    {"", "public_url", T_STR, 0, 0, "", 0, OFF(public_url), 0, NULL},
    {"", "kind", T_STR, 0, 0, "triplet", 0, OFF(kind), 0, "triplet|matching"},
    {"", "stimuli_dir", T_STR, 0, 0, "", 0, OFF(stimuli_dir), F_PATH, NULL},
    {"listen", "address", T_STR, 0, 0, "127.0.0.1", 0, OFF(listen_address), F_NONEMPTY, NULL},
    {"listen", "port", T_INT, 0, 65535, NULL, 8080, OFF(listen_port), 0, NULL},
    {"listen", "timeout_s", T_INT, 1, 3600, NULL, 30, OFF(listen_timeout_s), 0, NULL},
    {"listen", "request_timeout_s", T_INT, 1, 3600, NULL, 10, OFF(listen_request_timeout_s), 0, NULL},
    {"listen", "max_connections", T_INT, 1, 100000, NULL, 10000, OFF(listen_max_connections), 0, NULL},
    {"listen", "max_connections_per_ip", T_INT, 0, 100000, NULL, 64, OFF(listen_max_connections_per_ip), 0, NULL},
    {"listen", "threads", T_INT, 1, 64, NULL, 4, OFF(listen_threads), 0, NULL},
    {"listen", "trusted_proxies", T_STR, 0, 0, "", 0, OFF(listen_trusted_proxies), 0, NULL},
    {"protocol", "delay_ms", T_INT, 0, 600000, NULL, 3000, OFF(protocol.delay_ms), 0, NULL},
    {"protocol", "training_trials", T_INT, 0, 1000, NULL, 10, OFF(protocol.training_trials), 0, NULL},
    {"protocol", "training_max_errors", T_INT, 0, 1000, NULL, 2, OFF(protocol.training_max_errors), 0, NULL},
    {"protocol", "test_trials", T_INT, 1, 100000, NULL, 100, OFF(protocol.test_trials), 0, NULL},
    {"protocol", "validation_trials", T_INT, 0, 100000, NULL, 10, OFF(protocol.validation_trials), 0, NULL},
    {"protocol", "validation_min_consistency", T_NUM, 0, 1, NULL, 0.8, OFF(protocol.validation_min_consistency), 0, NULL},
    {"protocol", "screening", T_STR, 0, 0, "fair", 0, OFF(protocol.screening), 0, "fair|paper"},
    {"protocol", "screening_action", T_STR, 0, 0, "reject", 0, OFF(protocol.screening_action), 0, "reject|flag"},
    {"protocol", "assignment_timeout_s", T_INT, 1, 30 * 86400, NULL, 3600, OFF(protocol.assignment_timeout_s), 0, NULL},
    {"protocol", "allow_repeat_workers", T_BOOL, 0, 1, NULL, 0, OFF(protocol.allow_repeat_workers), 0, NULL},
    {"protocol", "completion_code", T_STR, 0, 0, "", 0, OFF(protocol.completion_code), 0, NULL},
    {"protocol", "image_variants", T_INT, 0, 16, NULL, 4, OFF(protocol.image_variants), 0, NULL},
    {"protocol", "image_padding", T_BOOL, 0, 1, NULL, 1, OFF(protocol.image_padding), 0, NULL},
    {"access", "entry_key", T_STR, 0, 0, "", 0, OFF(access.entry_key), 0, NULL},
    {"access", "session_starts_per_ip", T_INT, 0, 1000000, NULL, 0, OFF(access.session_starts_per_ip), 0, NULL},
    {"access", "session_start_window_s", T_INT, 1, 7 * 86400, NULL, 3600, OFF(access.session_start_window_s), 0, NULL},
    {"access", "admin_failures_per_ip", T_INT, 1, 100000, NULL, 60, OFF(access.admin_failures_per_ip), 0, NULL},
    {"access", "admin_failure_window_s", T_INT, 1, 86400, NULL, 600, OFF(access.admin_failure_window_s), 0, NULL},
    {"sampling", "batch_size", T_INT, 1, 10000000, NULL, 400, OFF(sampling.batch_size), 0, NULL},
    {"sampling", "responses_per_triplet", T_INT, 1, 1000, NULL, 5, OFF(sampling.responses_per_triplet), 0, NULL},
    {"sampling", "max_iterations", T_INT, 1, 100000, NULL, 15, OFF(sampling.max_iterations), 0, NULL},
    {"sampling", "min_mean_info_gain", T_NUM, 0, 1e9, NULL, 1e-6, OFF(sampling.min_mean_info_gain), 0, NULL},
    {"sampling", "min_prediction_change", T_NUM, 0, 1, NULL, 0, OFF(sampling.min_prediction_change), 0, NULL},
    {"sampling", "early_start", T_NUM, 0, 1, NULL, 0.5, OFF(sampling.early_start), 0, NULL},
    {"sampling", "early_margin", T_NUM, 0, 1000, NULL, 2, OFF(sampling.early_margin), 0, NULL},
    {"sampling", "selector", T_STR, 0, 0, "adaptive", 0, OFF(sampling.selector), 0, "adaptive|random"},
    {"sampling", "lambda", T_NUM, 0, 1e9, NULL, 26, OFF(sampling.lambda), 0, NULL},
    {"sampling", "lambda_responses", T_NUM, 1, 1e12, NULL, 30000, OFF(sampling.lambda_responses), 0, NULL},
    {"sampling", "lambda_power", T_NUM, 0, 2, NULL, 0.5, OFF(sampling.lambda_power), 0, NULL},
    {"sampling", "sample_power", T_NUM, 0, 8, NULL, 1, OFF(sampling.sample_power), 0, NULL},
    {"sampling", "epig_targets", T_INT, 0, 20000, NULL, 0, OFF(sampling.epig_targets), 0, NULL},
    {"sampling", "min_agreement", T_NUM, 0, 1, NULL, 0.65, OFF(sampling.min_agreement), 0, NULL},
    {"sampling", "response_model", T_STR, 0, 0, "softmax", 0, OFF(sampling.response_model), 0, "softmax|crowd_kernel"},
    {"sampling", "final_cv", T_BOOL, 0, 1, NULL, 0, OFF(sampling.final_cv), 0, NULL},
    {"sampling", "rescore_asked", T_BOOL, 0, 1, NULL, 0, OFF(sampling.rescore_asked), 0, NULL},
    {"sampling", "dimensions", T_INT, 0, 1000, NULL, 0, OFF(sampling.dimensions), 0, NULL},
    {"sampling", "refine_iterations", T_INT, 0, 100000, NULL, 100, OFF(sampling.refine_iterations), 0, NULL},
    {"sampling", "seed", T_I64, 0, 9007199254740991.0, NULL, 0, OFF(sampling.seed), 0, NULL},
    /* The participant page's text and options. */
    {"study", "title", T_STR, 0, 0, "Which two look most alike?", 0, OFF(study.title), F_NONEMPTY, NULL},
    {"study", "contact", T_STR, 0, 0, "", 0, OFF(study.contact), 0, NULL},
    {"study", "consent_file", T_STR, 0, 0, "", 0, OFF(study.consent_file), F_PATH, NULL},
    {"study", "instructions_file", T_STR, 0, 0, "", 0, OFF(study.instructions_file), F_PATH, NULL},
    {"study", "item", T_STR, 0, 0, "picture", 0, OFF(study.item), F_NONEMPTY, NULL},
    {"study", "items", T_STR, 0, 0, "pictures", 0, OFF(study.items), F_NONEMPTY, NULL},
    {"study", "break_every", T_INT, 0, 100000, NULL, 0, OFF(study.break_every), 0, NULL},
    {"study", "show_time_remaining", T_BOOL, 0, 1, NULL, 1, OFF(study.show_time_remaining), 0, NULL},
    {"study", "seconds_per_trial", T_INT, 0, 600, NULL, 4, OFF(study.seconds_per_trial), 0, NULL},
    {"study", "fallback_code", T_STR, 0, 0, "", 0, OFF(study.fallback_code), 0, NULL},
    {"study", "kiosk", T_BOOL, 0, 1, NULL, 0, OFF(study.kiosk), 0, NULL},
    {"prolific", "completed_code", T_STR, 0, 0, "", 0, OFF(prolific.completed_code), 0, NULL},
    {"prolific", "screened_out_code", T_STR, 0, 0, "", 0, OFF(prolific.screened_out_code), 0, NULL},
    {"prolific", "failure_code", T_STR, 0, 0, "", 0, OFF(prolific.failure_code), 0, NULL},
    /* the perceptual space (server/space/space_live.c) */
    {"space", "dimensions", T_INT, 1, 1000, NULL, 4, OFF(space.dimensions), 0, NULL},
    {"space", "length_scale", T_NUM, 0, 1e12, NULL, 0, OFF(space.length_scale), 0, NULL},
    {"space", "mu", T_NUM, 0, 1e6, NULL, 0, OFF(space.mu), 0, NULL},
    {"space", "embedding", T_STR, 0, 0, "", 0, OFF(space.embedding), 0, NULL},
    {"space", "images", T_STR, 0, 0, "", 0, OFF(space.images), 0, NULL},
    {"space", "brdf_dir", T_STR, 0, 0, "", 0, OFF(space.brdf_dir), 0, NULL},
};
#define N_FIELDS (sizeof fields / sizeof fields[0])

static const char *const sections[] = {"listen", "protocol", "sampling", "study", "prolific", "access", "space"};

typedef struct {
    Config *cfg;
    const char *file; /* for messages */
    char **errmsg;
    int seen[N_FIELDS];
} Loader;

static int is_comment(const char *key) { return key[0] == '/' && key[1] == '/'; }

static char *resolve(const char *dir, const char *p)
{
    if (p[0] == '/')
        return xstrdup(p);
    return xasprintf("%s/%s", dir, p);
}

static char *qualified(const char *section, const char *key)
{
    return section[0] ? xasprintf("%s.%s", section, key) : xstrdup(key);
}

static int fail(Loader *L, const char *section, const char *key, const char *what)
{
    char *q = qualified(section, key);
    set_err(L->errmsg, "%s: %s: %s", L->file, q ? q : key, what);
    free(q);
    return -1;
}

/* A JSON string without embedded NUL; NULL if v is not one. */
static const char *plain_string(json_t *v)
{
    if (!json_is_string(v))
        return NULL;
    const char *s = json_string_value(v);
    return strlen(s) == json_string_length(v) ? s : NULL;
}

static int set_field(Loader *L, const Field *f, json_t *v)
{
    char *base = (char *)L->cfg;
    char buf[160];
    switch (f->type) {
    case T_STR: {
        const char *s = plain_string(v);
        if (!s)
            return fail(L, f->section, f->key, "must be a string");
        if ((f->flags & F_NONEMPTY) && !s[0])
            return fail(L, f->section, f->key, "must not be empty");
        if (f->choices) {
            size_t n = strlen(s);
            const char *c = f->choices;
            int ok = 0;
            while (*c && !ok) {
                const char *bar = strchr(c, '|');
                size_t len = bar ? (size_t)(bar - c) : strlen(c);
                ok = len == n && !strncmp(c, s, n);
                c += len + (bar ? 1 : 0);
            }
            if (!ok) {
                snprintf(buf, sizeof buf, "must be one of %s", f->choices);
                return fail(L, f->section, f->key, buf);
            }
        }
        char **dst = (char **)(base + f->offset);
        char *val = (f->flags & F_PATH) && s[0] ? resolve(L->cfg->dir, s) : xstrdup(s);
        if (!val)
            return fail(L, f->section, f->key, "out of memory");
        free(*dst);
        *dst = val;
        return 0;
    }
    case T_BOOL:
        if (!json_is_boolean(v))
            return fail(L, f->section, f->key, "must be true or false");
        *(int *)(base + f->offset) = json_is_true(v);
        return 0;
    case T_INT:
    case T_I64: {
        if (!json_is_integer(v)) {
            snprintf(buf, sizeof buf, "must be an integer in [%.0f, %.0f]", f->min, f->max);
            return fail(L, f->section, f->key, buf);
        }
        json_int_t x = json_integer_value(v);
        if ((double)x < f->min || (double)x > f->max) {
            snprintf(buf, sizeof buf, "must be an integer in [%.0f, %.0f]", f->min, f->max);
            return fail(L, f->section, f->key, buf);
        }
        if (f->type == T_INT)
            *(int *)(base + f->offset) = (int)x;
        else
            *(int64_t *)(base + f->offset) = (int64_t)x;
        return 0;
    }
    case T_NUM: {
        if (!json_is_number(v)) {
            snprintf(buf, sizeof buf, "must be a number in [%g, %g]", f->min, f->max);
            return fail(L, f->section, f->key, buf);
        }
        double x = json_number_value(v);
        if (!(x >= f->min && x <= f->max)) {
            snprintf(buf, sizeof buf, "must be a number in [%g, %g]", f->min, f->max);
            return fail(L, f->section, f->key, buf);
        }
        *(double *)(base + f->offset) = x;
        return 0;
    }
    }
    return -1;
}

static int set_defaults(Loader *L)
{
    char *base = (char *)L->cfg;
    for (size_t i = 0; i < N_FIELDS; i++) {
        const Field *f = &fields[i];
        switch (f->type) {
        case T_STR:
            if (f->def_str && !(*(char **)(base + f->offset) = xstrdup(f->def_str)))
                return fail(L, f->section, f->key, "out of memory");
            break;
        case T_BOOL:
        case T_INT:
            *(int *)(base + f->offset) = (int)f->def_num;
            break;
        case T_I64:
            *(int64_t *)(base + f->offset) = (int64_t)f->def_num;
            break;
        case T_NUM:
            *(double *)(base + f->offset) = f->def_num;
            break;
        }
    }
    return 0;
}

/* The scalar keys of one object (top level or a section). */
static int walk_object(Loader *L, const char *section, json_t *obj)
{
    const char *key;
    json_t *v;
    json_object_foreach(obj, key, v) {
        if (is_comment(key))
            continue;
        if (!section[0]) {
            int is_section = 0;
            for (size_t s = 0; s < sizeof sections / sizeof sections[0]; s++)
                if (!strcmp(key, sections[s])) {
                    if (!json_is_object(v))
                        return fail(L, "", key, "must be an object");
                    if (walk_object(L, sections[s], v) < 0)
                        return -1;
                    is_section = 1;
                }
            if (is_section || !strcmp(key, "stimuli") || !strcmp(key, "training") ||
                !strcmp(key, "matching"))
                continue;
        }
        /* The study's two lists have their own parsers (parse_study_lists). */
        if (!strcmp(section, "study") && (!strcmp(key, "preview") || !strcmp(key, "questions")))
            continue;
        size_t i = 0;
        while (i < N_FIELDS && (strcmp(fields[i].section, section) || strcmp(fields[i].key, key)))
            i++;
        if (i == N_FIELDS)
            return fail(L, section, key, "unknown key (keys starting with // are comments)");
        if (set_field(L, &fields[i], v) < 0)
            return -1;
        L->seen[i] = 1;
    }
    return 0;
}

static int valid_id(const char *s)
{
    if (!s[0] || strlen(s) > 64)
        return 0;
    for (const char *p = s; *p; p++)
        if (!((*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9') ||
              *p == '.' || *p == '_' || *p == '-'))
            return 0;
    return 1;
}

/* A relative path that cannot leave its folder: no leading '/', no empty,
 * "." or ".." segments, no backslash, no control characters. */
static int safe_relpath(const char *p)
{
    if (!p[0] || p[0] == '/')
        return 0;
    const char *seg = p;
    for (;;) {
        const char *end = strchr(seg, '/');
        size_t n = end ? (size_t)(end - seg) : strlen(seg);
        if (n == 0 || (n == 1 && seg[0] == '.') || (n == 2 && seg[0] == '.' && seg[1] == '.'))
            return 0;
        if (!end)
            break;
        seg = end + 1;
    }
    for (const unsigned char *c = (const unsigned char *)p; *c; c++)
        if (*c < 0x20 || *c == '\\' || *c == 0x7f)
            return 0;
    return 1;
}

static int is_regular_file(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

static int parse_stimuli(Loader *L, json_t *arr)
{
    Config *cfg = L->cfg;
    char key[64], buf[512];
    if (!json_is_array(arr) || json_array_size(arr) < 3)
        return fail(L, "", "stimuli", "must be an array of at least 3 stimuli");
    if (json_array_size(arr) > 100000)
        return fail(L, "", "stimuli", "too many stimuli");
    size_t n = json_array_size(arr);
    cfg->stimuli = calloc(n, sizeof *cfg->stimuli);
    if (!cfg->stimuli)
        return fail(L, "", "stimuli", "out of memory");
    for (size_t i = 0; i < n; i++) {
        json_t *s = json_array_get(arr, i);
        ConfigStimulus *cs = &cfg->stimuli[i];
        cfg->n_stimuli = (int)i + 1;
        snprintf(key, sizeof key, "stimuli[%zu]", i);
        if (!json_is_object(s))
            return fail(L, "", key, "must be an object {id, image, data?}");
        const char *k;
        json_t *v;
        json_object_foreach(s, k, v) {
            if (is_comment(k))
                continue;
            snprintf(key, sizeof key, "stimuli[%zu].%s", i, k);
            const char *str = plain_string(v);
            if (strcmp(k, "id") && strcmp(k, "image") && strcmp(k, "data") && strcmp(k, "image_2x"))
                return fail(L, "", key, "unknown key (expected id, image, image_2x, data)");
            if (!str)
                return fail(L, "", key, "must be a string");
            if (!strcmp(k, "id")) {
                if (!valid_id(str))
                    return fail(L, "", key, "must be 1-64 characters of [A-Za-z0-9._-]");
                cs->id = xstrdup(str);
            } else if (!strcmp(k, "image") || !strcmp(k, "image_2x")) {
                if (!safe_relpath(str))
                    return fail(L, "", key, cfg->stimuli_dir[0]
                                                ? "must be a relative path under stimuli_dir without '..'"
                                                : "must be a relative path under static_dir without '..'");
                char **dst = !strcmp(k, "image") ? &cs->image : &cs->image_2x;
                free(*dst);
                /* The URL path: a study's own folder is served at /study/. */
                *dst = cfg->stimuli_dir[0] ? xasprintf("study/%s", str) : xstrdup(str);
            } else {
                if (!str[0])
                    return fail(L, "", key, "must not be empty");
                cs->data = resolve(cfg->dir, str);
            }
        }
        snprintf(key, sizeof key, "stimuli[%zu]", i);
        if (!cs->id)
            return fail(L, "", key, "missing key 'id'");
        if (!cs->image)
            return fail(L, "", key, "missing key 'image'");
        for (size_t j = 0; j < i; j++)
            if (!strcmp(cfg->stimuli[j].id, cs->id)) {
                snprintf(buf, sizeof buf, "duplicate id '%s' (also stimuli[%zu])", cs->id, j);
                snprintf(key, sizeof key, "stimuli[%zu].id", i);
                return fail(L, "", key, buf);
            }
        for (int two = 0; two < 2; two++) {
            const char *url = two ? cs->image_2x : cs->image;
            if (!url)
                continue;
            char *img = cfg->stimuli_dir[0] ? xasprintf("%s/%s", cfg->stimuli_dir, url + 6)
                                            : xasprintf("%s/%s", cfg->static_dir, url);
            int ok = img && is_regular_file(img);
            if (!ok) {
                snprintf(buf, sizeof buf, "no such file: %s", img ? img : url);
                free(img);
                snprintf(key, sizeof key, "stimuli[%zu].%s", i, two ? "image_2x" : "image");
                return fail(L, "", key, buf);
            }
            if (two)
                cs->file_2x = img;
            else
                cs->file = img;
        }
        if (cs->data && !is_regular_file(cs->data)) {
            snprintf(buf, sizeof buf, "no such file: %s", cs->data);
            snprintf(key, sizeof key, "stimuli[%zu].data", i);
            return fail(L, "", key, buf);
        }
    }
    return 0;
}

static int parse_training(Loader *L, json_t *arr)
{
    Config *cfg = L->cfg;
    char key[64], buf[256];
    if (!arr) {
        cfg->n_training = 0;
        return 0;
    }
    if (!json_is_array(arr))
        return fail(L, "", "training", "must be an array of {stimuli: [3 ids], pair: [p, q]}");
    size_t n = json_array_size(arr);
    cfg->training = calloc(n ? n : 1, sizeof *cfg->training);
    if (!cfg->training)
        return fail(L, "", "training", "out of memory");
    for (size_t i = 0; i < n; i++) {
        json_t *t = json_array_get(arr, i);
        ConfigTraining *ct = &cfg->training[i];
        cfg->n_training = (int)i + 1;
        snprintf(key, sizeof key, "training[%zu]", i);
        if (!json_is_object(t))
            return fail(L, "", key, "must be an object {stimuli: [3 ids], pair: [p, q]}");
        const char *k;
        json_t *v;
        int have_s = 0, have_p = 0;
        json_object_foreach(t, k, v) {
            if (is_comment(k))
                continue;
            snprintf(key, sizeof key, "training[%zu].%s", i, k);
            if (!strcmp(k, "stimuli")) {
                if (!json_is_array(v) || json_array_size(v) != 3)
                    return fail(L, "", key, "must be an array of 3 stimulus ids");
                for (int j = 0; j < 3; j++) {
                    const char *id = plain_string(json_array_get(v, (size_t)j));
                    int idx = id ? config_stimulus_index(cfg, id) : -1;
                    if (idx < 0) {
                        snprintf(buf, sizeof buf, "element %d is not a stimulus id", j);
                        return fail(L, "", key, buf);
                    }
                    ct->stim[j] = idx;
                }
                have_s = 1;
            } else if (!strcmp(k, "pair")) {
                json_t *p = json_array_get(v, 0), *q = json_array_get(v, 1);
                if (!json_is_array(v) || json_array_size(v) != 2 || !json_is_integer(p) ||
                    !json_is_integer(q))
                    return fail(L, "", key, "must be two distinct positions 0-2");
                json_int_t a = json_integer_value(p), b = json_integer_value(q);
                if (a < 0 || a > 2 || b < 0 || b > 2 || a == b)
                    return fail(L, "", key, "must be two distinct positions 0-2");
                ct->pair[0] = (int)(a < b ? a : b);
                ct->pair[1] = (int)(a < b ? b : a);
                have_p = 1;
            } else {
                return fail(L, "", key, "unknown key (expected stimuli, pair)");
            }
        }
        snprintf(key, sizeof key, "training[%zu]", i);
        if (!have_s || !have_p)
            return fail(L, "", key, have_s ? "missing key 'pair'" : "missing key 'stimuli'");
        /* The correct pair must be a real answer: its two images alike is the point. */
        int odd = 3 - ct->pair[0] - ct->pair[1];
        if (ct->stim[odd] == ct->stim[ct->pair[0]] || ct->stim[odd] == ct->stim[ct->pair[1]]) {
            snprintf(key, sizeof key, "training[%zu].pair", i);
            return fail(L, "", key, "the odd one out must differ from both stimuli of the pair");
        }
    }
    return 0;
}

static int cross_checks(Loader *L)
{
    Config *cfg = L->cfg;
    ProtocolConfig *p = &cfg->protocol;
    SamplingConfig *s = &cfg->sampling;
    char buf[256];
    if (!strcmp(cfg->kind, "matching")) /* no triplets, protocol/sampling unused */
        return 0;
    if (p->training_trials > cfg->n_training) {
        snprintf(buf, sizeof buf, "is %d but training lists only %d triplets", p->training_trials,
                 cfg->n_training);
        return fail(L, "protocol", "training_trials", buf);
    }
    if (p->validation_trials > p->test_trials)
        return fail(L, "protocol", "validation_trials", "must not exceed protocol.test_trials");
    if (p->test_trials > s->batch_size)
        return fail(L, "protocol", "test_trials",
                    "must not exceed sampling.batch_size (a participant never sees a triplet twice)");
    for (const char *k = cfg->access.entry_key; *k; k++) /* it goes into links as is */
        if (!((*k >= 'a' && *k <= 'z') || (*k >= 'A' && *k <= 'Z') || (*k >= '0' && *k <= '9') ||
              *k == '-' || *k == '_' || *k == '.' || *k == '~') || k - cfg->access.entry_key >= 128)
            return fail(L, "access", "entry_key", "must be at most 128 characters of [A-Za-z0-9._~-]");
    int64_t n = cfg->n_stimuli, all = n * (n - 1) * (n - 2) / 6;
    if (s->batch_size > all) {
        snprintf(buf, sizeof buf, "is %d but %d stimuli give only %lld triplets", s->batch_size,
                 cfg->n_stimuli, (long long)all);
        return fail(L, "sampling", "batch_size", buf);
    }
    return 0;
}

static int stimulus_index_cb(const void *cfg, const char *id)
{
    return config_stimulus_index(cfg, id);
}

/* A whole text file (at most 256 KiB) into a new string; NULL with *why set. */
static char *slurp(const char *path, const char **why)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        *why = "no such file";
        return NULL;
    }
    enum { MAX = 256 * 1024 };
    char *buf = malloc(MAX + 1);
    size_t n = buf ? fread(buf, 1, MAX + 1, f) : 0;
    int bad = ferror(f);
    fclose(f);
    if (!buf || bad || n > MAX || memchr(buf, '\0', n)) {
        *why = !buf ? "out of memory" : bad ? "cannot read" : n > MAX ? "larger than 256 KiB" : "not a text file";
        free(buf);
        return NULL;
    }
    buf[n] = '\0';
    return buf;
}

/* study.preview (three stimulus ids), study.questions, and the consent and
 * instructions files. */
static int parse_study_lists(Loader *L, json_t *study)
{
    Config *cfg = L->cfg;
    StudyConfig *st = &cfg->study;
    char key[96], buf[600];
    json_t *pv = study ? json_object_get(study, "preview") : NULL;
    for (int j = 0; j < 3; j++)
        st->preview[j] = j; /* the first three stimuli */
    if (pv) {
        if (!json_is_array(pv) || json_array_size(pv) != 3)
            return fail(L, "study", "preview", "must be an array of 3 stimulus ids");
        for (int j = 0; j < 3; j++) {
            const char *id = plain_string(json_array_get(pv, (size_t)j));
            int idx = id ? config_stimulus_index(cfg, id) : -1;
            if (idx < 0) {
                snprintf(buf, sizeof buf, "element %d is not a stimulus id", j);
                return fail(L, "study", "preview", buf);
            }
            st->preview[j] = idx;
        }
    }
    json_t *qs = study ? json_object_get(study, "questions") : NULL;
    if (qs) {
        if (!json_is_array(qs) || json_array_size(qs) > 50)
            return fail(L, "study", "questions", "must be an array of at most 50 {id, label, type, options?, required?}");
        size_t n = json_array_size(qs);
        st->questions = calloc(n ? n : 1, sizeof *st->questions);
        if (!st->questions)
            return fail(L, "study", "questions", "out of memory");
        for (size_t i = 0; i < n; i++) {
            json_t *q = json_array_get(qs, i), *v;
            ConfigQuestion *cq = &st->questions[i];
            st->n_questions = (int)i + 1;
            snprintf(key, sizeof key, "questions[%zu]", i);
            if (!json_is_object(q))
                return fail(L, "study", key, "must be an object {id, label, type, options?, required?}");
            const char *k;
            json_object_foreach(q, k, v) {
                if (is_comment(k))
                    continue;
                snprintf(key, sizeof key, "questions[%zu].%s", i, k);
                if (!strcmp(k, "required")) {
                    if (!json_is_boolean(v))
                        return fail(L, "study", key, "must be true or false");
                    cq->required = json_is_true(v);
                } else if (!strcmp(k, "options")) {
                    size_t m = json_array_size(v);
                    if (!json_is_array(v) || m < 2 || m > 50)
                        return fail(L, "study", key, "must be an array of 2-50 strings");
                    cq->options = calloc(m, sizeof *cq->options);
                    if (!cq->options)
                        return fail(L, "study", key, "out of memory");
                    for (size_t o = 0; o < m; o++) {
                        const char *t = plain_string(json_array_get(v, o));
                        if (!t || !t[0] || strlen(t) > 200)
                            return fail(L, "study", key, "must be an array of 2-50 strings (1-200 characters)");
                        cq->options[o] = xstrdup(t);
                        cq->n_options = (int)o + 1;
                    }
                } else if (!strcmp(k, "id") || !strcmp(k, "label") || !strcmp(k, "type")) {
                    const char *t = plain_string(v);
                    if (!t)
                        return fail(L, "study", key, "must be a string");
                    if (!strcmp(k, "id") && !valid_id(t))
                        return fail(L, "study", key, "must be 1-64 characters of [A-Za-z0-9._-]");
                    if (!strcmp(k, "label") && (!t[0] || strlen(t) > 1000))
                        return fail(L, "study", key, "must be 1-1000 characters");
                    if (!strcmp(k, "type") && strcmp(t, "text") && strcmp(t, "number") && strcmp(t, "choice"))
                        return fail(L, "study", key, "must be one of text|number|choice");
                    char **dst = !strcmp(k, "id") ? &cq->id : !strcmp(k, "label") ? &cq->label : &cq->type;
                    free(*dst);
                    *dst = xstrdup(t);
                } else {
                    return fail(L, "study", key, "unknown key (expected id, label, type, options, required)");
                }
            }
            snprintf(key, sizeof key, "questions[%zu]", i);
            if (!cq->id || !cq->label || !cq->type)
                return fail(L, "study", key, "needs id, label and type");
            if (!strcmp(cq->type, "choice") != (cq->n_options > 0))
                return fail(L, "study", key, "options are given for, and only for, type choice");
            for (size_t j = 0; j < i; j++)
                if (!strcmp(st->questions[j].id, cq->id))
                    return fail(L, "study", key, "duplicate id");
        }
    }
    const char *why = NULL;
    if (st->consent_file[0] && !(st->consent_html = slurp(st->consent_file, &why))) {
        snprintf(buf, sizeof buf, "%s: %s", why, st->consent_file);
        return fail(L, "study", "consent_file", buf);
    }
    if (st->instructions_file[0] && !(st->instructions_html = slurp(st->instructions_file, &why))) {
        snprintf(buf, sizeof buf, "%s: %s", why, st->instructions_file);
        return fail(L, "study", "instructions_file", buf);
    }
    return 0;
}

int config_estimated_minutes(const Config *cfg)
{
    const ProtocolConfig *p = &cfg->protocol;
    int64_t trials = (int64_t)p->training_trials + p->test_trials + p->validation_trials;
    int64_t ms = trials * ((int64_t)p->delay_ms + 1000LL * cfg->study.seconds_per_trial) + 120000;
    return (int)((ms + 59999) / 60000);
}

Config *config_load(const char *path, char **errmsg)
{
    json_error_t jerr;
    Loader L = {0};
    L.errmsg = errmsg;
    L.file = path;
    Config *cfg = calloc(1, sizeof *cfg);
    json_t *root = NULL;
    if (!cfg) {
        set_err(errmsg, "%s: out of memory", path);
        return NULL;
    }
    L.cfg = cfg;
    cfg->path = xstrdup(path);
    const char *slash = strrchr(path, '/');
    cfg->dir = slash ? xasprintf("%.*s", (int)(slash - path), path) : xstrdup(".");
    if (slash == path) { /* a file in "/" */
        free(cfg->dir);
        cfg->dir = xstrdup("/");
    }
    if (!cfg->path || !cfg->dir || set_defaults(&L) < 0)
        goto fail;
    root = json_load_file(path, JSON_REJECT_DUPLICATES, &jerr);
    if (!root) {
        set_err(errmsg, "%s:%d:%d: %s", path, jerr.line, jerr.column, jerr.text);
        goto fail;
    }
    if (!json_is_object(root)) {
        set_err(errmsg, "%s: the config must be a JSON object", path);
        goto fail;
    }
    if (walk_object(&L, "", root) < 0)
        goto fail;
    for (size_t i = 0; i < N_FIELDS; i++)
        if ((fields[i].flags & F_REQUIRED) && !L.seen[i]) {
            fail(&L, fields[i].section, fields[i].key, "missing (required)");
            goto fail;
        }
    json_t *stim = json_object_get(root, "stimuli");
    if (!stim) {
        fail(&L, "", "stimuli", "missing (required)");
        goto fail;
    }
    struct stat st; /* stimuli are checked against static_dir, so it comes first */
    if (stat(cfg->static_dir, &st) != 0 || !S_ISDIR(st.st_mode)) {
        char buf[256];
        snprintf(buf, sizeof buf, "not a folder: %s", cfg->static_dir);
        fail(&L, "", "static_dir", buf);
        goto fail;
    }
    json_t *m = json_object_get(root, "matching"); /* match_config.c */
    if (!strcmp(cfg->kind, "matching") != !!m) {
        fail(&L, "", m ? "matching" : "kind",
             m ? "only with \"kind\": \"matching\"" : "\"matching\" needs a matching section");
        goto fail;
    }
    if (cfg->stimuli_dir[0] && (stat(cfg->stimuli_dir, &st) != 0 || !S_ISDIR(st.st_mode))) {
        char buf[256];
        snprintf(buf, sizeof buf, "not a folder: %s", cfg->stimuli_dir);
        fail(&L, "", "stimuli_dir", buf);
        goto fail;
    }
    char *perr = NULL;
    if (proxy_list_parse(cfg->listen_trusted_proxies, &cfg->trusted_proxies, &perr) < 0) {
        fail(&L, "listen", "trusted_proxies", perr ? perr : "out of memory");
        free(perr);
        goto fail;
    }
    if (parse_stimuli(&L, stim) < 0 || parse_training(&L, json_object_get(root, "training")) < 0 ||
        parse_study_lists(&L, json_object_get(root, "study")) < 0 || cross_checks(&L) < 0)
        goto fail;
    if (m && !(cfg->matching = match_config_parse(m, path, stimulus_index_cb, cfg, errmsg)))
        goto fail;
    cfg->public_url_set = cfg->public_url[0] != '\0';
    if (!cfg->public_url_set) {
        free(cfg->public_url);
        cfg->public_url = xasprintf("http://%s:%d", cfg->listen_address, cfg->listen_port);
    } else {
        size_t len = strlen(cfg->public_url);
        while (len > 0 && cfg->public_url[len - 1] == '/')
            cfg->public_url[--len] = '\0'; /* links append "/..." */
    }
    json_decref(root);
    return cfg;
fail:
    if (errmsg && !*errmsg)
        set_err(errmsg, "%s: out of memory", path);
    json_decref(root);
    config_free(cfg);
    return NULL;
}

void config_free(Config *cfg)
{
    if (!cfg)
        return;
    char *base = (char *)cfg;
    for (size_t i = 0; i < N_FIELDS; i++)
        if (fields[i].type == T_STR)
            free(*(char **)(base + fields[i].offset));
    for (int i = 0; i < cfg->n_stimuli; i++) {
        free(cfg->stimuli[i].id);
        free(cfg->stimuli[i].image);
        free(cfg->stimuli[i].data);
        free(cfg->stimuli[i].file);
        free(cfg->stimuli[i].image_2x);
        free(cfg->stimuli[i].file_2x);
    }
    for (int i = 0; i < cfg->study.n_questions; i++) {
        ConfigQuestion *q = &cfg->study.questions[i];
        free(q->id);
        free(q->label);
        free(q->type);
        for (int o = 0; o < q->n_options; o++)
            free(q->options[o]);
        free(q->options);
    }
    free(cfg->study.questions);
    free(cfg->study.consent_html);
    free(cfg->study.instructions_html);
    free(cfg->stimuli);
    free(cfg->training);
    match_config_free(cfg->matching);
    proxy_list_free(cfg->trusted_proxies);
    free(cfg->path);
    free(cfg->dir);
    free(cfg);
}

int config_stimulus_index(const Config *cfg, const char *id)
{
    for (int i = 0; i < cfg->n_stimuli; i++)
        if (cfg->stimuli[i].id && !strcmp(cfg->stimuli[i].id, id))
            return i;
    return -1;
}
