/* platform_id.c: platform ids in their canonical case (platform_id.h). */
#include "platform_id.h"

#include <stdio.h>
#include <string.h>

static int is_hex24(const char *s)
{
    size_t n = strspn(s, "0123456789abcdefABCDEF");
    return n == 24 && !s[n];
}

char *platform_id_normalise(const char *platform, const char *id, char *out, size_t cap)
{
    snprintf(out, cap, "%s", id ? id : "");
    int upper = platform && !strcmp(platform, "mturk");
    int lower = platform && !strcmp(platform, "prolific") && is_hex24(out);
    for (char *c = out; *c; c++) {
        if (upper && *c >= 'a' && *c <= 'z')
            *c = (char)(*c - 'a' + 'A');
        else if (lower && *c >= 'A' && *c <= 'Z')
            *c = (char)(*c - 'A' + 'a');
    }
    return out;
}
