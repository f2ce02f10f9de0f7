/* mturk.c: ExternalQuestion XML and the per-assignment review decision. */
#include "mturk.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "xstr.h"

static int append(char **buf, size_t *len, size_t *cap, const char *s, size_t n)
{
    if (*len + n + 1 > *cap) {
        size_t c = *cap ? *cap : 256;
        while (c < *len + n + 1)
            c *= 2;
        char *p = realloc(*buf, c);
        if (!p)
            return -1;
        *buf = p;
        *cap = c;
    }
    memcpy(*buf + *len, s, n);
    *len += n;
    (*buf)[*len] = '\0';
    return 0;
}

int mturk_xml_escape(char **buf, size_t *len, size_t *cap, const char *s)
{
    for (; *s; s++) {
        const char *rep = NULL;
        switch (*s) {
        case '&': rep = "&amp;"; break;
        case '<': rep = "&lt;"; break;
        case '>': rep = "&gt;"; break;
        case '"': rep = "&quot;"; break;
        case '\'': rep = "&apos;"; break;
        default: break;
        }
        if (append(buf, len, cap, rep ? rep : s, rep ? strlen(rep) : 1) < 0)
            return -1;
    }
    return 0;
}

/* An absolute http(s) URL with a host and no whitespace or control bytes. */
static int check_url(const char *url, int allow_http, char **errmsg)
{
    const char *rest = NULL;
    if (!strncmp(url, "https://", 8))
        rest = url + 8;
    else if (!strncmp(url, "http://", 7)) {
        if (!allow_http) {
            *errmsg = xasprintf("MTurk only accepts https:// ExternalURLs, got '%s' "
                                 "(use --allow-http for a local dry run)", url);
            return -1;
        }
        rest = url + 7;
    } else {
        *errmsg = xasprintf("--url must start with https://, got '%s'", url);
        return -1;
    }
    if (!*rest || *rest == '/' || *rest == '?' || *rest == '#') {
        *errmsg = xasprintf("--url has no host: '%s'", url);
        return -1;
    }
    for (const unsigned char *p = (const unsigned char *)url; *p; p++)
        if (*p <= 0x20 || *p == 0x7f) {
            *errmsg = xasprintf("--url contains whitespace or a control character "
                                 "(percent-encode it): '%s'", url);
            return -1;
        }
    return 0;
}

int mturk_external_question(const char *url, int frame_height, int allow_http, char **out,
                            char **errmsg)
{
    char *esc = NULL;
    size_t len = 0, cap = 0;
    *out = NULL;
    *errmsg = NULL;
    if (!url || !*url) {
        *errmsg = xasprintf("no --url given");
        return -1;
    }
    if (check_url(url, allow_http, errmsg) < 0)
        return -1;
    if (frame_height < 0 || frame_height > 100000) {
        *errmsg = xasprintf("--frame-height must be 0..100000 pixels, got %d", frame_height);
        return -1;
    }
    if (mturk_xml_escape(&esc, &len, &cap, url) < 0 || !esc)
        goto oom;
    *out = xasprintf("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
                   "<ExternalQuestion xmlns=\"%s\">\n"
                   "  <ExternalURL>%s</ExternalURL>\n"
                   "  <FrameHeight>%d</FrameHeight>\n"
                   "</ExternalQuestion>\n",
                   MTURK_EXTERNAL_QUESTION_NS, esc, frame_height);
    free(esc);
    if (!*out)
        goto oom;
    return 0;
oom:
    free(esc);
    *errmsg = xasprintf("out of memory");
    return -1;
}

MturkDecision mturk_decide(const char *outcome, const char *assignment_id, int reject_mask,
                           int training_errors, int training_max_errors, double consistency,
                           double min_consistency, char **reason)
{
    char text[512];
    *reason = NULL;
    /* MTurk's preview id and empty ids are not assignments anyone can pay. */
    if (!assignment_id || !*assignment_id || !strcmp(assignment_id, "ASSIGNMENT_ID_NOT_AVAILABLE"))
        return MTURK_SKIP;
    if (!outcome)
        return MTURK_SKIP;
    if (!strcmp(outcome, "accepted"))
        return MTURK_APPROVE;
    if (!strcmp(outcome, "rejected_validation")) {
        if (!(reject_mask & MTURK_REJECT_VALIDATION))
            return MTURK_APPROVE;
        if (consistency >= 0 && min_consistency >= 0)
            snprintf(text, sizeof text,
                     "Your answers to repeated comparisons agreed %.0f%% of the time; "
                     "this HIT required at least %.0f%% agreement.",
                     100.0 * consistency, 100.0 * min_consistency);
        else
            snprintf(text, sizeof text,
                     "Your answers to repeated comparisons were not consistent enough.");
    } else if (!strcmp(outcome, "rejected_training")) {
        if (!(reject_mask & MTURK_REJECT_TRAINING))
            return MTURK_APPROVE;
        if (training_errors >= 0 && training_max_errors >= 0)
            snprintf(text, sizeof text,
                     "%d of the practice comparisons with an obvious answer were wrong; "
                     "at most %d were allowed.", training_errors, training_max_errors);
        else
            snprintf(text, sizeof text,
                     "Too many practice comparisons with an obvious answer were wrong.");
    } else {
        return MTURK_SKIP; /* unfinished or abandoned: nothing was submitted */
    }
    *reason = strdup(text);
    return MTURK_REJECT;
}
