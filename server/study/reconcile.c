/* reconcile.c: MTurk batch results and Prolific submissions, parsed. */
#include "reconcile.h"

#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "csv.h"
#include "platform_id.h"
#include "util.h"

const char *platform_name(Platform p)
{
    return p == PLATFORM_MTURK ? "mturk" : p == PLATFORM_PROLIFIC ? "prolific" : NULL;
}

Platform platform_from_name(const char *s)
{
    if (s && !strcmp(s, "mturk"))
        return PLATFORM_MTURK;
    if (s && !strcmp(s, "prolific"))
        return PLATFORM_PROLIFIC;
    return PLATFORM_UNKNOWN;
}

static int column(char **fields, int n, const char *name)
{
    for (int i = 0; i < n; i++) {
        const char *f = fields[i];
        if (i == 0 && !strncmp(f, "\xEF\xBB\xBF", 3)) /* a spreadsheet's BOM */
            f += 3;
        if (!strcasecmp(f, name))
            return i;
    }
    return -1;
}

static char *trimmed(const char *s)
{
    while (*s == ' ' || *s == '\t')
        s++;
    size_t n = strlen(s);
    while (n && (s[n - 1] == ' ' || s[n - 1] == '\t'))
        n--;
    return xasprintf("%.*s", (int)n, s);
}

/* An id trimmed and in the platform's form, as session start stores it. */
static char *platform_id(Platform p, const char *s)
{
    char *t = trimmed(s), buf[160];
    if (!t || strlen(t) >= sizeof buf)
        return t;
    platform_id_normalise(platform_name(p), t, buf, sizeof buf);
    free(t);
    return xstrdup(buf);
}

int reconcile_status_submitted(Platform p, const char *status)
{
    if (!status)
        return 0;
    if (p == PLATFORM_MTURK)
        return !strcasecmp(status, "Submitted") || !strcasecmp(status, "Approved");
    if (p == PLATFORM_PROLIFIC)
        return !strcasecmp(status, "APPROVED") || !strcasecmp(status, "AWAITING REVIEW");
    return 0;
}

void platform_records_free(PlatformRecord *recs, int n)
{
    for (int i = 0; recs && i < n; i++) {
        free(recs[i].worker_id);
        free(recs[i].assignment_id);
        free(recs[i].status);
        free(recs[i].completion_code);
    }
    free(recs);
}

int reconcile_parse(const char *text, Platform *platform, PlatformRecord **recs, int *n,
                    char **errmsg)
{
    CsvReader rd;
    csv_reader_init(&rd, text);
    PlatformRecord *out = NULL;
    int count = 0, cap = 0, rc = -1;
    *recs = NULL;
    *n = 0;
    int got = csv_next(&rd, errmsg);
    if (got <= 0) {
        if (got == 0)
            set_err(errmsg, "the file is empty (expected a header row)");
        goto done;
    }
    if (*platform == PLATFORM_UNKNOWN) {
        if (column(rd.fields, rd.n_fields, "WorkerId") >= 0 &&
            column(rd.fields, rd.n_fields, "AssignmentId") >= 0)
            *platform = PLATFORM_MTURK;
        else if (column(rd.fields, rd.n_fields, "Participant id") >= 0)
            *platform = PLATFORM_PROLIFIC;
        else {
            set_err(errmsg, "line 1: not an MTurk batch results CSV (WorkerId, AssignmentId) nor a"
                            " Prolific submissions export (Participant id)");
            goto done;
        }
    }
    static const char *const names[2][4] = {
        {"WorkerId", "AssignmentId", "AssignmentStatus", "Answer.completion_code"},
        {"Participant id", "Submission id", "Status", "Completion code"},
    };
    const char *const *nm = names[*platform];
    int ci[4];
    for (int k = 0; k < 4; k++) {
        ci[k] = column(rd.fields, rd.n_fields, nm[k]);
        if (ci[k] < 0 && (k == 0 || k == 2 || (k == 1 && *platform == PLATFORM_MTURK))) {
            set_err(errmsg, "line 1: no column '%s' (is this a %s export?)", nm[k],
                    platform_name(*platform));
            goto done;
        }
    }
    while ((got = csv_next(&rd, errmsg)) > 0) {
        if (rd.n_fields == 1 && !rd.fields[0][0])
            continue;
        const char *v[4];
        for (int k = 0; k < 4; k++)
            v[k] = ci[k] >= 0 && ci[k] < rd.n_fields ? rd.fields[ci[k]] : NULL;
        if (!v[0] || !v[0][0] || !v[2]) {
            set_err(errmsg, "line %d: no %s", rd.line, !v[0] || !v[0][0] ? nm[0] : nm[2]);
            goto done;
        }
        if (count == cap) {
            cap = cap ? 2 * cap : 64;
            PlatformRecord *nr = realloc(out, (size_t)cap * sizeof *nr);
            if (!nr) {
                set_err(errmsg, "out of memory");
                goto done;
            }
            out = nr;
        }
        PlatformRecord *r = &out[count++];
        memset(r, 0, sizeof *r);
        r->line = rd.line;
        r->worker_id = platform_id(*platform, v[0]);
        r->assignment_id = platform_id(*platform, v[1] ? v[1] : "");
        r->status = trimmed(v[2]);
        r->completion_code = v[3] && v[3][0] ? trimmed(v[3]) : NULL;
        if (!r->worker_id || !r->assignment_id || !r->status) {
            set_err(errmsg, "out of memory");
            goto done;
        }
    }
    if (got < 0)
        goto done;
    *recs = out;
    *n = count;
    out = NULL;
    rc = 0;
done:
    platform_records_free(out, count);
    csv_reader_free(&rd);
    return rc;
}
