/* test_config.c: config loading: defaults, comments, path resolution, and an
 * error naming the file and the key for every kind of broken config. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "config.h"
#include "config_warn.h"

static char dir[64];
static char path[128];

static void write_file(const char *p, const char *text)
{
    FILE *f = fopen(p, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
}

static int setup(void **state)
{
    (void)state;
    snprintf(dir, sizeof dir, "/tmp/triad_cfg_XXXXXX");
    if (!mkdtemp(dir))
        return -1;
    char p[160];
    snprintf(p, sizeof p, "%s/static", dir);
    mkdir(p, 0700);
    snprintf(p, sizeof p, "%s/static/img", dir);
    mkdir(p, 0700);
    for (int i = 0; i < 4; i++) {
        snprintf(p, sizeof p, "%s/static/img/s%d.png", dir, i);
        write_file(p, "png");
    }
    snprintf(p, sizeof p, "%s/brdf.bin", dir);
    write_file(p, "data");
    snprintf(path, sizeof path, "%s/exp.json", dir);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    return system(cmd) == 0 ? 0 : -1;
}

#define STIMULI                                                                                  \
    "\"stimuli\": [{\"id\": \"s0\", \"image\": \"img/s0.png\"}, {\"id\": \"s1\", \"image\": "     \
    "\"img/s1.png\", \"data\": \"brdf.bin\"}, {\"id\": \"s2\", \"image\": \"img/s2.png\"}, "      \
    "{\"id\": \"s3\", \"image\": \"img/s3.png\"}]"
#define TRAINING "\"training\": [{\"stimuli\": [\"s0\", \"s0\", \"s1\"], \"pair\": [1, 0]}]"
#define BASE "\"database\": \"exp.db\", \"static_dir\": \"static\", " STIMULI ", " TRAINING
/* A small protocol that fits 4 stimuli (C(4,3) = 4 triplets). */
#define SMALL "\"protocol\": {\"training_trials\": 1, \"test_trials\": 2, \"validation_trials\": 1}, " \
              "\"sampling\": {\"batch_size\": 4}"

/* Loads text as the config; returns the error (caller frees) or NULL. */
static char *load_error(const char *text)
{
    write_file(path, text);
    char *err = NULL;
    Config *cfg = config_load(path, &err);
    if (cfg) {
        config_free(cfg);
        return NULL;
    }
    assert_non_null(err);
    return err;
}

/* The error for text must name the file and contain every one of the words. */
static void expect_error(const char *text, const char *key, const char *words)
{
    char *err = load_error(text);
    if (!err)
        fail_msg("config loaded but should fail: %s", text);
    if (!strstr(err, path))
        fail_msg("error does not name the file: %s", err);
    if (key && !strstr(err, key))
        fail_msg("error does not name key '%s': %s", key, err);
    if (words && !strstr(err, words))
        fail_msg("error lacks '%s': %s", words, err);
    free(err);
}

static void loads_with_defaults_comments_and_resolved_paths(void **state)
{
    (void)state;
    write_file(path, "{\"//\": \"a comment\", \"// database\": 42, " BASE ", " SMALL "}");
    char *err = NULL;
    Config *cfg = config_load(path, &err);
    if (!cfg)
        fail_msg("%s", err);
    char want[200];
    snprintf(want, sizeof want, "%s/exp.db", dir);
    assert_string_equal(cfg->database, want);
    snprintf(want, sizeof want, "%s/static", dir);
    assert_string_equal(cfg->static_dir, want);
    snprintf(want, sizeof want, "%s/brdf.bin", dir);
    assert_string_equal(cfg->stimuli[1].data, want);
    assert_null(cfg->stimuli[0].data);
    assert_string_equal(cfg->stimuli[2].image, "img/s2.png");
    assert_int_equal(cfg->n_stimuli, 4);
    assert_int_equal(config_stimulus_index(cfg, "s3"), 3);
    assert_int_equal(config_stimulus_index(cfg, "nope"), -1);
    assert_int_equal(cfg->n_training, 1);
    assert_int_equal(cfg->training[0].pair[0], 0); /* sorted */
    assert_int_equal(cfg->training[0].pair[1], 1);
    /* The paper's defaults (§4). */
    assert_int_equal(cfg->protocol.delay_ms, 3000);
    assert_int_equal(cfg->protocol.training_max_errors, 2);
    assert_true(cfg->protocol.validation_min_consistency == 0.8);
    assert_int_equal(cfg->protocol.assignment_timeout_s, 3600);
    assert_false(cfg->protocol.allow_repeat_workers);
    assert_int_equal(cfg->sampling.responses_per_triplet, 5);
    assert_int_equal(cfg->sampling.max_iterations, 15);
    assert_true(cfg->sampling.min_mean_info_gain == 1e-6);
    assert_string_equal(cfg->sampling.selector, "adaptive");
    assert_string_equal(cfg->protocol.screening, "fair");
    assert_string_equal(cfg->protocol.screening_action, "reject");
    assert_string_equal(cfg->listen_address, "127.0.0.1");
    assert_int_equal(cfg->listen_port, 8080);
    assert_string_equal(cfg->admin_token_env, "TRIAD_ADMIN_TOKEN");
    assert_string_equal(cfg->public_url, "http://127.0.0.1:8080");
    assert_false(cfg->public_url_set);
    config_free(cfg);
    /* Absolute paths stay; public_url loses its trailing slash. */
    write_file(path, "{\"database\": \"/tmp/x.db\", \"public_url\": \"https://ex.org/study/\", "
                     "\"static_dir\": \"static\", " STIMULI ", " TRAINING ", " SMALL "}");
    cfg = config_load(path, &err);
    assert_non_null(cfg);
    assert_string_equal(cfg->database, "/tmp/x.db");
    assert_string_equal(cfg->public_url, "https://ex.org/study");
    assert_true(cfg->public_url_set);
    config_free(cfg);
}

static void the_shipped_example_config_loads(void **state)
{
    (void)state;
    /* config/example.json documents every key; it must stay loadable apart
     * from its stimulus files, so check it only for unknown keys and types. */
    char *err = NULL;
    Config *cfg = config_load("config/example.json", &err);
    if (cfg) {
        config_free(cfg);
        return;
    }
    assert_non_null(err);
    /* The example's images are not shipped; any other error is a schema drift. */
    if (!strstr(err, "no such file") && !strstr(err, "not a folder"))
        fail_msg("config/example.json: %s", err);
    free(err);
}

static void syntax_errors_name_line_and_column(void **state)
{
    (void)state;
    expect_error("{\"database\": \"x.db\",\n  \"static_dir\": }", ":2:", NULL);
    expect_error("[1, 2, 3]", NULL, "must be a JSON object");
    expect_error("{\"database\": \"a.db\", \"database\": \"b.db\"}", NULL, "duplicate");
    char *err = NULL;
    assert_null(config_load("/nonexistent/triad.json", &err));
    assert_non_null(strstr(err, "/nonexistent/triad.json"));
    free(err);
}

static void unknown_and_mistyped_keys(void **state)
{
    (void)state;
    expect_error("{" BASE ", \"colour\": 1}", "colour", "unknown key");
    expect_error("{" BASE ", \"protocol\": {\"delay\": 3000}}", "protocol.delay", "unknown key");
    expect_error("{" BASE ", \"protocol\": {\"delay_ms\": \"3000\"}}", "protocol.delay_ms", "integer");
    expect_error("{" BASE ", \"protocol\": {\"delay_ms\": 2.5}}", "protocol.delay_ms", "integer");
    expect_error("{" BASE ", \"protocol\": {\"delay_ms\": -1}}", "protocol.delay_ms", "integer");
    expect_error("{" BASE ", \"protocol\": {\"validation_min_consistency\": 1.5}}",
                 "protocol.validation_min_consistency", "number");
    expect_error("{" BASE ", \"protocol\": {\"allow_repeat_workers\": 1}}",
                 "protocol.allow_repeat_workers", "true or false");
    expect_error("{" BASE ", \"protocol\": 5}", "protocol", "object");
    expect_error("{" BASE ", \"listen\": {\"port\": 70000}}", "listen.port", "65535");
    expect_error("{" BASE ", \"sampling\": {\"selector\": \"clever\"}}", "sampling.selector",
                 "adaptive|random");
    expect_error("{" BASE ", \"sampling\": {\"seed\": -3}}", "sampling.seed", NULL);
    expect_error("{" BASE ", \"protocol\": {\"screening\": \"strict\"}}", "protocol.screening",
                 "fair|paper");
    expect_error("{" BASE ", \"protocol\": {\"screening_action\": \"warn\"}}",
                 "protocol.screening_action", "reject|flag");
    expect_error("{" BASE ", \"name\": \"\"}", "name", "empty");
    expect_error("{" BASE ", \"name\": null}", "name", "string");
}

/* The HTTP limits (listen.timeout_s, max_connections, max_connections_per_ip,
 * threads): defaults, and range errors naming the key. */
static void http_limits(void **state)
{
    (void)state;
    write_file(path, "{" BASE ", " SMALL "}");
    char *err = NULL;
    Config *cfg = config_load(path, &err);
    assert_non_null(cfg);
    assert_int_equal(cfg->listen_timeout_s, 30);
    assert_int_equal(cfg->listen_max_connections, 10000);
    assert_int_equal(cfg->listen_max_connections_per_ip, 64);
    assert_int_equal(cfg->listen_threads, 4);
    assert_int_equal(cfg->listen_request_timeout_s, 10);
    config_free(cfg);
    write_file(path, "{" BASE ", " SMALL ", \"listen\": {\"timeout_s\": 5, \"max_connections\": 10,"
                     " \"max_connections_per_ip\": 0, \"threads\": 1, \"request_timeout_s\": 2}}");
    cfg = config_load(path, &err);
    assert_non_null(cfg);
    assert_int_equal(cfg->listen_timeout_s, 5);
    assert_int_equal(cfg->listen_max_connections, 10);
    assert_int_equal(cfg->listen_max_connections_per_ip, 0);
    assert_int_equal(cfg->listen_threads, 1);
    assert_int_equal(cfg->listen_request_timeout_s, 2);
    config_free(cfg);
    expect_error("{" BASE ", \"listen\": {\"timeout_s\": 0}}", "listen.timeout_s", "integer");
    expect_error("{" BASE ", \"listen\": {\"max_connections\": 0}}", "listen.max_connections", NULL);
    expect_error("{" BASE ", \"listen\": {\"max_connections_per_ip\": -1}}",
                 "listen.max_connections_per_ip", NULL);
    expect_error("{" BASE ", \"listen\": {\"threads\": 65}}", "listen.threads", "64");
    expect_error("{" BASE ", \"listen\": {\"request_timeout_s\": 0}}", "listen.request_timeout_s", NULL);
}

/* trusted proxies, the access section and image variants: defaults
 * and errors naming the key. */
static void field_keys(void **state)
{
    (void)state;
    write_file(path, "{" BASE ", " SMALL "}");
    char *err = NULL;
    Config *cfg = config_load(path, &err);
    assert_non_null(cfg);
    assert_string_equal(cfg->listen_trusted_proxies, "");
    assert_int_equal(cfg->protocol.image_variants, 4);
    assert_int_equal(cfg->protocol.image_padding, 1);
    assert_string_equal(cfg->access.entry_key, "");
    assert_int_equal(cfg->access.session_starts_per_ip, 0);
    assert_int_equal(cfg->access.admin_failures_per_ip, 60);
    config_free(cfg);
    write_file(path, "{" BASE ", " SMALL ", \"listen\": {\"trusted_proxies\": \"10.0.0.0/8, ::1\"},"
                     " \"access\": {\"entry_key\": \"ab-C.9~_\", \"session_starts_per_ip\": 5}}");
    cfg = config_load(path, &err);
    assert_non_null(cfg);
    assert_string_equal(cfg->access.entry_key, "ab-C.9~_");
    assert_int_equal(cfg->access.session_starts_per_ip, 5);
    config_free(cfg);
    expect_error("{" BASE ", \"listen\": {\"trusted_proxies\": \"10.0.0.0/40\"}}",
                 "listen.trusted_proxies", "prefix length");
    expect_error("{" BASE ", \"listen\": {\"trusted_proxies\": \"proxy.local\"}}",
                 "listen.trusted_proxies", "proxy.local");
    expect_error("{" BASE ", " SMALL ", \"access\": {\"entry_key\": \"a b\"}}", "access.entry_key", "[A-Za-z0-9._~-]");
    expect_error("{" BASE ", \"access\": {\"colour\": 1}}", "access.colour", "unknown key");
    expect_error("{" BASE ", \"protocol\": {\"image_variants\": 17}}", "protocol.image_variants", "16");
}

static void missing_required_keys(void **state)
{
    (void)state;
    expect_error("{\"static_dir\": \"static\", " STIMULI ", " TRAINING "}", "database", "missing");
    expect_error("{\"database\": \"x.db\", " STIMULI ", " TRAINING "}", "static_dir", "missing");
    expect_error("{\"database\": \"x.db\", \"static_dir\": \"static\", " TRAINING "}", "stimuli",
                 "missing");
    expect_error("{\"database\": \"x.db\", \"static_dir\": \"nowhere\", " STIMULI "}", "static_dir",
                 "not a folder");
}

static void bad_stimuli(void **state)
{
    (void)state;
    const char *head = "{\"database\": \"x.db\", \"static_dir\": \"static\", ";
    char buf[1024];
#define TRY(stim, key, words)                                                         \
    do {                                                                              \
        snprintf(buf, sizeof buf, "%s\"stimuli\": %s, " SMALL "}", head, stim);       \
        expect_error(buf, key, words);                                                \
    } while (0)
    TRY("[{\"id\": \"s0\", \"image\": \"img/s0.png\"}]", "stimuli", "at least 3");
    TRY("{\"id\": \"s0\"}", "stimuli", "array");
    TRY("[{\"id\": \"s0\", \"image\": \"img/s0.png\"}, {\"id\": \"s0\", \"image\": \"img/s1.png\"},"
        " {\"id\": \"s2\", \"image\": \"img/s2.png\"}]", "stimuli[1].id", "duplicate");
    TRY("[{\"id\": \"s 0\", \"image\": \"img/s0.png\"}, {\"id\": \"s1\", \"image\": \"img/s1.png\"},"
        " {\"id\": \"s2\", \"image\": \"img/s2.png\"}]", "stimuli[0].id", "A-Za-z0-9");
    TRY("[{\"id\": \"s0\", \"image\": \"img/s0.png\"}, {\"id\": \"s1\", \"image\": \"img/s9.png\"},"
        " {\"id\": \"s2\", \"image\": \"img/s2.png\"}]", "stimuli[1].image", "no such file");
    TRY("[{\"id\": \"s0\", \"image\": \"../exp.json\"}, {\"id\": \"s1\", \"image\": \"img/s1.png\"},"
        " {\"id\": \"s2\", \"image\": \"img/s2.png\"}]", "stimuli[0].image", "..");
    TRY("[{\"id\": \"s0\", \"image\": \"/etc/passwd\"}, {\"id\": \"s1\", \"image\": \"img/s1.png\"},"
        " {\"id\": \"s2\", \"image\": \"img/s2.png\"}]", "stimuli[0].image", "relative");
    TRY("[{\"id\": \"s0\"}, {\"id\": \"s1\", \"image\": \"img/s1.png\"},"
        " {\"id\": \"s2\", \"image\": \"img/s2.png\"}]", "stimuli[0]", "image");
    TRY("[{\"id\": \"s0\", \"image\": \"img/s0.png\", \"colour\": 1}, {\"id\": \"s1\", \"image\": "
        "\"img/s1.png\"}, {\"id\": \"s2\", \"image\": \"img/s2.png\"}]", "stimuli[0].colour", "unknown");
    TRY("[{\"id\": \"s0\", \"image\": \"img/s0.png\", \"data\": \"gone.bin\"}, {\"id\": \"s1\", "
        "\"image\": \"img/s1.png\"}, {\"id\": \"s2\", \"image\": \"img/s2.png\"}]", "stimuli[0].data",
        "no such file");
    TRY("[{\"id\": \"s0\", \"image\": \"img/s0.png\"}, 7, {\"id\": \"s2\", \"image\": \"img/s2.png\"}]",
        "stimuli[1]", "object");
#undef TRY
}

/* Sizes that load but cannot work well are warned about. */
static int count_warnings(const char *text, const char *words)
{
    write_file(path, text);
    char *err = NULL, **w = NULL;
    Config *cfg = config_load(path, &err);
    if (!cfg)
        fail_msg("%s", err);
    int n = config_warnings(cfg, &w), hit = 0;
    assert_true(n >= 0);
    for (int i = 0; i < n; i++) {
        hit += words && strstr(w[i], words) != NULL;
        free(w[i]);
    }
    free(w);
    config_free(cfg);
    return words ? hit : n;
}

static void warnings_about_sizes_that_cannot_work(void **state)
{
    (void)state;
    /* 15 batches of 4 of the 4 triplets there are; one slip rejects; training rejects nobody. */
    const char *bad = "{" BASE ", " SMALL "}";
    assert_int_equal(count_warnings(bad, "only 4"), 1);
    assert_int_equal(count_warnings(bad, "one inconsistent repeat rejects"), 1);
    assert_int_equal(count_warnings(bad, "rejects nobody"), 1);
    assert_int_equal(count_warnings("{" BASE ", \"protocol\": {\"training_trials\": 1, "
                                    "\"training_max_errors\": 0, \"test_trials\": 2, "
                                    "\"validation_trials\": 2, \"validation_min_consistency\": 0.5},"
                                    " \"sampling\": {\"batch_size\": 4, \"max_iterations\": 1,"
                                    " \"selector\": \"random\"}}", NULL),
                     0);
    assert_int_equal(count_warnings("{" BASE ", \"protocol\": {\"training_trials\": 1, "
                                    "\"test_trials\": 2, \"validation_trials\": 1},"
                                    " \"sampling\": {\"batch_size\": 4, \"max_iterations\": 1,"
                                    " \"min_mean_info_gain\": 2}}", "log2(3)"),
                     1);
}

static void bad_training_and_cross_checks(void **state)
{
    (void)state;
    const char *head = "{\"database\": \"x.db\", \"static_dir\": \"static\", " STIMULI ", ";
    char buf[2048];
#define TRY(rest, key, words)                                  \
    do {                                                       \
        snprintf(buf, sizeof buf, "%s%s}", head, rest);        \
        expect_error(buf, key, words);                         \
    } while (0)
    TRY("\"training\": [{\"stimuli\": [\"s0\", \"s0\", \"zz\"], \"pair\": [0, 1]}], " SMALL,
        "training[0].stimuli", "not a stimulus id");
    TRY("\"training\": [{\"stimuli\": [\"s0\", \"s0\"], \"pair\": [0, 1]}], " SMALL,
        "training[0].stimuli", "3");
    TRY("\"training\": [{\"stimuli\": [\"s0\", \"s0\", \"s1\"], \"pair\": [1, 1]}], " SMALL,
        "training[0].pair", "distinct");
    TRY("\"training\": [{\"stimuli\": [\"s0\", \"s0\", \"s1\"], \"pair\": [0, 3]}], " SMALL,
        "training[0].pair", "0-2");
    TRY("\"training\": [{\"stimuli\": [\"s0\", \"s1\", \"s0\"], \"pair\": [0, 1]}], " SMALL,
        "training[0].pair", "odd one out");
    TRY("\"training\": [{\"stimuli\": [\"s0\", \"s0\", \"s1\"]}], " SMALL, "training[0]", "pair");
    TRY("\"training\": [{\"stimuli\": [\"s0\", \"s0\", \"s1\"], \"pair\": [0, 1], \"x\": 1}], " SMALL,
        "training[0].x", "unknown");
    TRY(TRAINING ", \"protocol\": {\"training_trials\": 2, \"test_trials\": 2, \"validation_trials\": 1},"
        " \"sampling\": {\"batch_size\": 4}", "protocol.training_trials", "only 1");
    TRY(TRAINING ", \"protocol\": {\"training_trials\": 1, \"test_trials\": 2, \"validation_trials\": 3},"
        " \"sampling\": {\"batch_size\": 4}", "protocol.validation_trials", "test_trials");
    TRY(TRAINING ", \"protocol\": {\"training_trials\": 1, \"test_trials\": 5, \"validation_trials\": 1},"
        " \"sampling\": {\"batch_size\": 4}", "protocol.test_trials", "batch_size");
    TRY(TRAINING ", \"protocol\": {\"training_trials\": 1, \"test_trials\": 2, \"validation_trials\": 1},"
        " \"sampling\": {\"batch_size\": 5}", "sampling.batch_size", "only 4 triplets");
#undef TRY
}

/* the study section, its lists, stimuli_dir and the duration estimate. */
static void study_section(void **state)
{
    (void)state;
    char p[200];
    snprintf(p, sizeof p, "%s/consent.html", dir);
    write_file(p, "<p>Consent</p>\n");
    snprintf(p, sizeof p, "%s/own", dir);
    mkdir(p, 0700);
    for (int i = 0; i < 4; i++) {
        snprintf(p, sizeof p, "%s/own/s%d.png", dir, i);
        write_file(p, "png");
    }
    snprintf(p, sizeof p, "%s/own/s1@2x.png", dir);
    write_file(p, "png");
#define OWN                                                                                       \
    "\"database\": \"exp.db\", \"static_dir\": \"static\", \"stimuli_dir\": \"own\", \"stimuli\": [" \
    "{\"id\": \"s0\", \"image\": \"s0.png\"}, {\"id\": \"s1\", \"image\": \"s1.png\", \"image_2x\": " \
    "\"s1@2x.png\"}, {\"id\": \"s2\", \"image\": \"s2.png\"}, {\"id\": \"s3\", \"image\": \"s3.png\"}], " TRAINING
    write_file(path, "{" OWN ", " SMALL ", \"study\": {\"title\": \"T\", \"consent_file\": \"consent.html\", "
                     "\"break_every\": 2, \"preview\": [\"s3\", \"s2\", \"s1\"], \"questions\": ["
                     "{\"id\": \"age\", \"label\": \"Age\", \"type\": \"number\"}, {\"id\": \"hand\", "
                     "\"label\": \"Hand\", \"type\": \"choice\", \"options\": [\"l\", \"r\"], \"required\": true}]}, "
                     "\"prolific\": {\"completed_code\": \"C1\", \"screened_out_code\": \"S1\"}}");
    char *err = NULL;
    Config *cfg = config_load(path, &err);
    if (!cfg)
        fail_msg("%s", err);
    assert_string_equal(cfg->stimuli[0].image, "study/s0.png"); /* served at /study/ */
    assert_string_equal(cfg->stimuli[1].image_2x, "study/s1@2x.png");
    assert_non_null(strstr(cfg->stimuli[1].file_2x, "/own/s1@2x.png"));
    assert_null(cfg->stimuli[0].image_2x);
    assert_string_equal(cfg->study.title, "T");
    assert_string_equal(cfg->study.consent_html, "<p>Consent</p>\n");
    assert_null(cfg->study.instructions_html);
    assert_string_equal(cfg->study.items, "pictures");
    assert_int_equal(cfg->study.break_every, 2);
    assert_int_equal(cfg->study.preview[0], 3);
    assert_int_equal(cfg->study.n_questions, 2);
    assert_int_equal(cfg->study.questions[1].n_options, 2);
    assert_true(cfg->study.questions[1].required);
    assert_string_equal(cfg->prolific.completed_code, "C1");
    assert_string_equal(cfg->prolific.failure_code, "");
    /* (1 + 2 + 1) trials x (3 s + 4 s) + 2 min = 148 s -> 3 minutes */
    assert_int_equal(config_estimated_minutes(cfg), 3);
    config_free(cfg);

    expect_error("{" OWN ", " SMALL ", \"study\": {\"consent_file\": \"nope.html\"}}", "study.consent_file",
                 "no such file");
    expect_error("{" OWN ", " SMALL ", \"study\": {\"preview\": [\"s0\", \"s1\"]}}", "study.preview",
                 "3 stimulus ids");
    expect_error("{" OWN ", " SMALL ", \"study\": {\"preview\": [\"s0\", \"s1\", \"zz\"]}}", "study.preview",
                 "element 2");
    expect_error("{" OWN ", " SMALL ", \"study\": {\"questions\": [{\"id\": \"a\", \"label\": \"A\", "
                 "\"type\": \"choice\"}]}}", "study.questions[0]", "only for, type choice");
    expect_error("{" OWN ", " SMALL ", \"study\": {\"questions\": [{\"id\": \"a\", \"label\": \"A\", "
                 "\"type\": \"date\"}]}}", "study.questions[0].type", "text|number|choice");
    expect_error("{" OWN ", " SMALL ", \"study\": {\"questions\": [{\"id\": \"a\", \"label\": \"A\", \"type\": "
                 "\"text\"}, {\"id\": \"a\", \"label\": \"B\", \"type\": \"text\"}]}}", "study.questions[1]",
                 "duplicate id");
    expect_error("{" OWN ", " SMALL ", \"study\": {\"colour\": true}}", "study.colour", "unknown key");
    expect_error("{\"database\": \"exp.db\", \"static_dir\": \"static\", \"stimuli_dir\": \"missing\", " STIMULI
                 ", " TRAINING ", " SMALL "}", "stimuli_dir", "not a folder");
    /* Under stimuli_dir the image must be there, not under static_dir. */
    expect_error("{\"database\": \"exp.db\", \"static_dir\": \"static\", \"stimuli_dir\": \"own\", " STIMULI
                 ", " TRAINING ", " SMALL "}", "stimuli[0].image", "no such file");
#undef OWN
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(loads_with_defaults_comments_and_resolved_paths),
        cmocka_unit_test(the_shipped_example_config_loads),
        cmocka_unit_test(syntax_errors_name_line_and_column),
        cmocka_unit_test(unknown_and_mistyped_keys),
        cmocka_unit_test(http_limits),
        cmocka_unit_test(field_keys),
        cmocka_unit_test(missing_required_keys),
        cmocka_unit_test(bad_stimuli),
        cmocka_unit_test(bad_training_and_cross_checks),
        cmocka_unit_test(study_section),
        cmocka_unit_test(warnings_about_sizes_that_cannot_work),
    };
    return cmocka_run_group_tests_name("config", tests, setup, teardown);
}
