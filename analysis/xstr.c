/* xstr.c: malloc'd printf, strdup and error messages (see xstr.h). */
#include "xstr.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

char *xvasprintf(const char *fmt, va_list ap)
{
    va_list ap2;
    va_copy(ap2, ap);
    int n = vsnprintf(NULL, 0, fmt, ap2);
    va_end(ap2);
    if (n < 0)
        return NULL;
    char *s = malloc((size_t)n + 1);
    if (s)
        vsnprintf(s, (size_t)n + 1, fmt, ap);
    return s;
}

char *xasprintf(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    char *s = xvasprintf(fmt, ap);
    va_end(ap);
    return s;
}

char *xstrdup(const char *s)
{
    if (!s)
        return NULL;
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

void set_err(char **errmsg, const char *fmt, ...)
{
    if (!errmsg || *errmsg)
        return;
    va_list ap;
    va_start(ap, fmt);
    *errmsg = xvasprintf(fmt, ap);
    va_end(ap);
}

void put_err(char **errmsg, const char *fmt, ...)
{
    if (!errmsg)
        return;
    va_list ap;
    va_start(ap, fmt);
    *errmsg = xvasprintf(fmt, ap);
    va_end(ap);
}
