/* static_files.c: files under static_dir, served at / with their MIME types.
 * No request path leaves the folder: "." and ".." segments, hidden files,
 * backslashes and control characters are refused outright, and the resolved
 * real path (symlinks followed) must still lie under the folder's real path. */
#define _XOPEN_SOURCE 700 /* realpath */
#include <fcntl.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include "handlers.h"
#include "util.h"

static const struct {
    const char *ext;
    const char *type;
} mime_types[] = {
    {".html", "text/html; charset=utf-8"},
    {".htm", "text/html; charset=utf-8"},
    {".css", "text/css; charset=utf-8"},
    {".js", "text/javascript; charset=utf-8"},
    {".mjs", "text/javascript; charset=utf-8"},
    {".json", "application/json"},
    {".map", "application/json"},
    {".txt", "text/plain; charset=utf-8"},
    {".md", "text/plain; charset=utf-8"},
    {".csv", "text/csv; charset=utf-8"},
    {".png", "image/png"},
    {".jpg", "image/jpeg"},
    {".jpeg", "image/jpeg"},
    {".gif", "image/gif"},
    {".webp", "image/webp"},
    {".svg", "image/svg+xml"},
    {".ico", "image/x-icon"},
    {".woff2", "font/woff2"},
    {".woff", "font/woff"},
    {".wasm", "application/wasm"},
};

#define CSP_PAGE                                                                          \
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "     \
    "connect-src 'self'; font-src 'self'; object-src 'none'; base-uri 'self'; "           \
    "form-action 'self' https: http:"

static const char *mime_type(const char *path)
{
    const char *dot = strrchr(path, '.');
    const char *slash = strrchr(path, '/');
    if (dot && (!slash || dot > slash))
        for (size_t i = 0; i < sizeof mime_types / sizeof mime_types[0]; i++)
            if (!strcasecmp(dot, mime_types[i].ext))
                return mime_types[i].type;
    return "application/octet-stream";
}

/* Whether the URL path (starting with '/') is one we are willing to map. */
static int safe_url_path(const char *url)
{
    if (url[0] != '/' || strlen(url) > 1024)
        return 0;
    for (const unsigned char *c = (const unsigned char *)url; *c; c++)
        if (*c < 0x20 || *c == 0x7f || *c == '\\')
            return 0;
    const char *seg = url + 1;
    while (*seg) {
        const char *end = strchr(seg, '/');
        size_t n = end ? (size_t)(end - seg) : strlen(seg);
        if (n == 0 && end) /* "//" */
            return 0;
        if (n > 0 && seg[0] == '.') /* ".", "..", hidden files */
            return 0;
        if (!end)
            break;
        seg = end + 1;
    }
    return 1;
}

enum MHD_Result handle_static(Request *r)
{
    const char *root = r->app->static_root, *url = r->url;
    if (!safe_url_path(url))
        return http_reply_error(r, ERR_NOT_FOUND, NULL);
    /* A study's own stimuli folder (stimuli_dir) is served at /study/; the
     * page itself always comes from the installed static_dir. */
    if (r->app->study_root && !strncmp(url, "/study/", 7)) {
        root = r->app->study_root;
        url += 6;
    }
    size_t n = strlen(url);
    /* A folder path gets its index.html. */
    char *path = xasprintf("%s%s%s", root, url, url[n - 1] == '/' ? "index.html" : "");
    char real[PATH_MAX];
    int fd = -1;
    enum MHD_Result ret;
    size_t rl = strlen(root);
    if (!path || !realpath(path, real) || strncmp(real, root, rl) || real[rl] != '/') {
        ret = http_reply_error(r, ERR_NOT_FOUND, NULL);
        goto cleanup;
    }
    struct stat st;
    fd = open(real, O_RDONLY | O_CLOEXEC);
    if (fd < 0 || fstat(fd, &st) < 0 || !S_ISREG(st.st_mode)) {
        ret = http_reply_error(r, ERR_NOT_FOUND, NULL);
        goto cleanup;
    }
    struct MHD_Response *resp = MHD_create_response_from_fd((uint64_t)st.st_size, fd);
    if (!resp) {
        ret = MHD_NO;
        goto cleanup;
    }
    fd = -1; /* the response owns it now */
    const char *type = mime_type(real);
    MHD_add_response_header(resp, "Content-Type", type);
    MHD_add_response_header(resp, "X-Content-Type-Options", "nosniff");
    MHD_add_response_header(resp, "Referrer-Policy", "no-referrer");
    if (!strncmp(type, "text/html", 9)) {
        /* The pages load only their own scripts, styles, images and API; the
         * completion form posts to MTurk (turk_submit_to, http(s)). No
         * frame-ancestors for the participant page: MTurk shows it in an
         * iframe; the dashboard is never framed (clickjacking). */
        size_t rn = strlen(real);
        int dashboard = rn >= 11 && !strcmp(real + rn - 11, "/admin.html");
        MHD_add_response_header(resp, "Content-Security-Policy",
                                dashboard ? CSP_PAGE "; frame-ancestors 'none'" : CSP_PAGE);
        if (dashboard)
            MHD_add_response_header(resp, "X-Frame-Options", "DENY");
    }
    /* Images (stimuli) may be cached; pages and scripts are revalidated. */
    MHD_add_response_header(resp, "Cache-Control",
                            strncmp(type, "image/", 6) ? "no-cache" : "public, max-age=3600");
    ret = MHD_queue_response(r->conn, MHD_HTTP_OK, resp);
    MHD_destroy_response(resp);
cleanup:
    if (fd >= 0)
        close(fd);
    free(path);
    return ret;
}
