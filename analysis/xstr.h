/* xstr.h: malloc'd strings and the `char **errmsg` convention, shared by
 * analysis/ and server/ (STYLE.md: error text comes back through
 * char **errmsg, which the caller frees; never a static buffer).
 *
 * One implementation for the whole tree: vsnprintf into a buffer of the
 * exact size, so it is plain C11 (no _GNU_SOURCE vasprintf).
 */
#ifndef TRIAD_XSTR_H
#define TRIAD_XSTR_H

#include <stdarg.h>

/* printf into a new string (the caller frees); NULL when out of memory or
 * on a format error. */
char *xasprintf(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

/* The same with a va_list (ap is consumed as by vsnprintf). */
char *xvasprintf(const char *fmt, va_list ap) __attribute__((format(printf, 1, 0)));

/* A copy of s (the caller frees); NULL for NULL or out of memory. */
char *xstrdup(const char *s);

/* Sets *errmsg to a new message (the caller frees) unless errmsg is NULL or
 * *errmsg is already set: the first, innermost error wins, so a caller may
 * add a generic message after a callee failed without losing the precise
 * one or leaking it.  *errmsg must start as NULL. */
void set_err(char **errmsg, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* Stores a new message in *errmsg (the caller frees) whatever it held, which
 * is neither read nor freed; nothing when errmsg is NULL.  The convention of
 * the numerical modules (responses_io, embedding, sdpa, batch_select,
 * infogain, response_model, like gnmds and cv): their callers may pass a
 * pointer left over from an earlier error they already freed. */
void put_err(char **errmsg, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

#endif
