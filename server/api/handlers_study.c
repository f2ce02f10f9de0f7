/* handlers_study.c: a researcher's own study:
 *   GET  /api/v1/study                   public study info for the page, and
 *        ?worker_id=&assignment_id=      whether this participant may start
 *   POST /api/v1/sessions/{s}/questions  the end-of-study questions step
 *   GET  /api/v1/admin/export/questions.csv, /api/v1/admin/export/prolific.csv */
#include <stdlib.h>
#include <string.h>

#include "exports.h"
#include "handlers.h"
#include "store_study.h"
#include "util.h"

static const char *arg(Request *r, const char *name)
{
    return MHD_lookup_connection_value(r->conn, MHD_GET_ARGUMENT_KIND, name);
}

static json_t *url_list(const Config *cfg, const int idx[3], int hi)
{
    json_t *a = json_array();
    for (int k = 0; k < 3 && a; k++) {
        const ConfigStimulus *c = &cfg->stimuli[idx[k]];
        json_array_append_new(a, json_string(hi && c->image_2x ? c->image_2x : c->image));
    }
    return a;
}

static json_t *questions_json(const StudyConfig *st)
{
    json_t *a = json_array();
    for (int i = 0; i < st->n_questions && a; i++) {
        const ConfigQuestion *q = &st->questions[i];
        json_t *o = json_pack("{s:s, s:s, s:s, s:b}", "id", q->id, "label", q->label, "type",
                              q->type, "required", q->required);
        if (o && q->n_options) {
            json_t *opts = json_array();
            for (int k = 0; k < q->n_options && opts; k++)
                json_array_append_new(opts, json_string(q->options[k]));
            json_object_set_new(o, "options", opts);
        }
        json_array_append_new(a, o);
    }
    return a;
}

static int plain_id(const char *s)
{
    size_t n = s ? strlen(s) : 0;
    if (n < 1 || n > 128)
        return 0;
    for (const char *p = s; *p; p++)
        if (!((*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9') ||
              strchr("._:@-", *p)))
            return 0;
    return 1;
}

enum MHD_Result handle_study_info(Request *r)
{
    const Config *cfg = r->app->cfg;
    const StudyConfig *st = &cfg->study;
    const ProtocolConfig *p = &cfg->protocol;
    const char *worker = arg(r, "worker_id"), *assignment = arg(r, "assignment_id");
    if (worker && !plain_id(worker))
        worker = NULL;
    if (assignment && !plain_id(assignment))
        assignment = NULL;
    if (r->app->match)
        return handle_match_study_info(r, worker, assignment);
    int accepting = 0, taken = 0, resumes = 0;
    char *err = NULL;
    if (store_study_status(r->app->store, worker, assignment, &accepting, &taken, &resumes, &err) < 0) {
        return http_reply_internal(r, err);
    }
    json_t *o = json_pack(
        "{s:s, s:s, s:o, s:o, s:s, s:s, s:i, s:{s:i, s:i}, s:i, s:i, s:b, s:s, s:s, s:b,"
        " s:o, s:o, s:o, s:b, s:b}",
        "title", st->title, "contact", st->contact, "consent_html",
        st->consent_html ? json_string(st->consent_html) : json_null(), "instructions_html",
        st->instructions_html ? json_string(st->instructions_html) : json_null(), "item", st->item,
        "items", st->items, "estimated_minutes", config_estimated_minutes(cfg), "trials",
        "training", p->training_trials, "experiment", p->test_trials + p->validation_trials,
        "delay_ms", p->delay_ms, "break_every", st->break_every, "show_time_remaining",
        st->show_time_remaining, "fallback_code", st->fallback_code, "prolific_failure_code",
        cfg->prolific.failure_code, "kiosk", st->kiosk, "preview", url_list(cfg, st->preview, 0),
        "preview_2x", url_list(cfg, st->preview, 1), "questions", questions_json(st), "accepting",
        accepting, "taken_part", taken);
    json_object_set_new(o, "seconds_per_trial", json_integer(st->seconds_per_trial));
    json_object_set_new(o, "resumes", json_boolean(resumes));
    return http_reply_json(r, MHD_HTTP_OK, o);
}

/* Checks answers against study.questions; NULL if fine, else the message. */
static const char *check_answers(const StudyConfig *st, json_t *answers, char *buf, size_t n)
{
    const char *key;
    json_t *v;
    json_object_foreach(answers, key, v) {
        int i = 0;
        while (i < st->n_questions && strcmp(st->questions[i].id, key))
            i++;
        if (i == st->n_questions) {
            snprintf(buf, n, "answers: no question '%.64s'", key);
            return buf;
        }
    }
    for (int i = 0; i < st->n_questions; i++) {
        const ConfigQuestion *q = &st->questions[i];
        v = json_object_get(answers, q->id);
        if (!v || json_is_null(v) || (json_is_string(v) && !json_string_length(v))) {
            if (q->required) {
                snprintf(buf, n, "answers.%s is required", q->id);
                return buf;
            }
            continue;
        }
        if (!strcmp(q->type, "number")) {
            if (!json_is_number(v)) {
                snprintf(buf, n, "answers.%s must be a number", q->id);
                return buf;
            }
        } else if (!json_is_string(v) || json_string_length(v) > 2000 ||
                   strlen(json_string_value(v)) != json_string_length(v)) {
            snprintf(buf, n, "answers.%s must be a string of at most 2000 characters", q->id);
            return buf;
        } else if (!strcmp(q->type, "choice")) {
            int ok = 0;
            for (int k = 0; k < q->n_options && !ok; k++)
                ok = !strcmp(q->options[k], json_string_value(v));
            if (!ok) {
                snprintf(buf, n, "answers.%s must be one of the options", q->id);
                return buf;
            }
        }
    }
    return NULL;
}

enum MHD_Result handle_session_questions(Request *r)
{
    const StudyConfig *st = &r->app->cfg->study;
    enum MHD_Result ret;
    if (!st->n_questions)
        return http_reply_error(r, ERR_NOT_FOUND, "this study has no questions step");
    json_t *body = http_json_body(r, &ret);
    if (!body)
        return ret;
    char msg[200];
    json_t *answers = json_object_get(body, "answers");
    const char *bad = json_is_object(answers) ? check_answers(st, answers, msg, sizeof msg)
                                              : "answers must be an object {question id: answer}";
    if (bad) {
        ret = http_reply_error(r, ERR_BAD_REQUEST, bad);
        json_decref(body);
        return ret;
    }
    char *text = json_dumps(answers, JSON_COMPACT | JSON_SORT_KEYS), *err = NULL;
    ErrCode code = text ? store_questions_save(r->app->store, r->param, text, now_ms(), &err)
                        : ERR_INTERNAL;
    ret = code == ERR_NONE ? http_reply_json(r, MHD_HTTP_OK, json_pack("{s:b}", "saved", 1))
                           : http_reply_error(r, code, err);
    free(text);
    free(err);
    json_decref(body);
    return ret;
}

static enum MHD_Result csv_reply(Request *r, int rc, char *body, size_t len, char *err,
                                 const char *filename)
{
    enum MHD_Result ret;
    if (rc < 0)
        ret = http_reply_error(r, ERR_INTERNAL, err);
    else
        ret = http_reply_bytes(r, MHD_HTTP_OK, "text/csv; charset=utf-8", body, len, filename);
    free(body);
    free(err);
    return ret;
}

enum MHD_Result handle_export_questions(Request *r)
{
    char *body = NULL, *err = NULL;
    size_t len = 0;
    int rc = store_questions_csv(r->app->store, &body, &len, &err);
    return csv_reply(r, rc, body, len, err, "questions.csv");
}

enum MHD_Result handle_export_prolific(Request *r)
{
    int mask = exports_reject_mask(arg(r, "reject"));
    if (mask < 0)
        return http_reply_error(r, ERR_BAD_REQUEST,
                                "reject must be a comma-separated list of validation, training, or none");
    char *body = NULL, *err = NULL;
    size_t len = 0;
    int rc = exports_prolific_csv(r->app->store, now_ms(), mask, &body, &len, &err);
    return csv_reply(r, rc, body, len, err, "prolific.csv");
}
