/* config_ready.c: what a study lacks before real participants (config_ready.h). */
#include "config_ready.h"

#include <ctype.h>
#include <stdlib.h>
#include <string.h>

#include "util.h"

int config_placeholder(const char *html, char *out, size_t cap)
{
    for (const char *p = html ? html : ""; *p; p++) {
        if (!strncmp(p, "<!--", 4)) {
            const char *end = strstr(p + 4, "-->");
            if (!end)
                return 0;
            p = end + 2;
            continue;
        }
        if (p[0] != '[' || !isalpha((unsigned char)p[1]))
            continue;
        const char *close = memchr(p, ']', strnlen(p, 400));
        if (!close)
            continue;
        size_t n = (size_t)(close - p + 1);
        if (cap) {
            size_t k = n < cap - 1 ? n : cap - 1;
            memcpy(out, p, k);
            out[k] = '\0';
            for (char *c = out; *c; c++) /* one line in the log */
                if (*c == '\n' || *c == '\r' || *c == '\t')
                    *c = ' ';
        }
        return 1;
    }
    return 0;
}

int config_not_ready(const Config *cfg, char ***out)
{
    char *v[4];
    int n = 0, oom = 0;
    *out = NULL;
    const ProlificConfig *pc = &cfg->prolific;
    if (!pc->completed_code[0] || !pc->screened_out_code[0] || !pc->failure_code[0]) {
        v[n++] = xasprintf(
            "prolific: %s%s%s%s%s empty: a Prolific participant would be shown a random code that "
            "Prolific cannot recognise; copy the study's codes from Prolific's settings (only "
            "MTurk and other platforms use per-session codes)",
            !pc->completed_code[0] ? "completed_code" : "",
            !pc->completed_code[0] && (!pc->screened_out_code[0] || !pc->failure_code[0]) ? ", " : "",
            !pc->screened_out_code[0] ? "screened_out_code" : "",
            !pc->screened_out_code[0] && !pc->failure_code[0] ? ", " : "",
            !pc->failure_code[0] ? "failure_code" : "");
    }
    char ph[120];
    const StudyConfig *st = &cfg->study;
    if (config_placeholder(st->consent_html, ph, sizeof ph))
        v[n++] = xasprintf("study.consent_file: %s still holds the placeholder \"%s\": participants "
                           "would consent to an unfinished text", st->consent_file, ph);
    if (config_placeholder(st->instructions_html, ph, sizeof ph))
        v[n++] = xasprintf("study.instructions_file: %s still holds the placeholder \"%s\"",
                           st->instructions_file, ph);
    if (!st->contact || !st->contact[0])
        v[n++] = xasprintf("study.contact is empty: participants see no one to write to on the "
                           "consent and error screens");
    for (int i = 0; i < n; i++)
        oom |= !v[i];
    if (oom || !n) {
        for (int i = 0; i < n; i++)
            free(v[i]);
        return oom ? -1 : 0;
    }
    char **arr = malloc((size_t)n * sizeof *arr);
    if (!arr) {
        for (int i = 0; i < n; i++)
            free(v[i]);
        return -1;
    }
    memcpy(arr, v, (size_t)n * sizeof *arr);
    *out = arr;
    return n;
}
