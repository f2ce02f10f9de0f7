/* wire_images.c: stimulus variants in memory, and the per-trial variant choice. */
#include "wire_images.h"

#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "util.h"

typedef struct {
    unsigned char *data;
    size_t len;
} Blob;

struct WireImages {
    int n_stimuli, K;     /* K >= 1 blobs per stimulus */
    Blob *blobs;          /* [stim * K + v] */
    Blob *blobs2;         /* the same for stimuli[].image_2x (srcset); empty blobs where none */
    const char **types;   /* [stim]: media type */
    size_t total;
};

static uint64_t mix64(uint64_t x)
{
    x += 0x9e3779b97f4a7c15ULL;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
}

static const char *type_of(const char *path)
{
    const char *dot = strrchr(path, '.');
    if (!dot)
        return "application/octet-stream";
    if (!strcasecmp(dot, ".png"))
        return "image/png";
    if (!strcasecmp(dot, ".jpg") || !strcasecmp(dot, ".jpeg"))
        return "image/jpeg";
    if (!strcasecmp(dot, ".webp"))
        return "image/webp";
    if (!strcasecmp(dot, ".gif"))
        return "image/gif";
    return "application/octet-stream";
}

static int read_file(const char *path, Blob *b, char **errmsg)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        set_err(errmsg, "cannot open %s", path);
        return -1;
    }
    size_t cap = 1 << 16, n = 0;
    unsigned char *buf = malloc(cap);
    size_t got;
    while (buf && (got = fread(buf + n, 1, cap - n, f)) > 0) {
        n += got;
        if (n == cap) {
            unsigned char *nb = cap < ((size_t)1 << 28) ? realloc(buf, cap * 2) : NULL;
            if (!nb) {
                free(buf);
                buf = NULL;
                break;
            }
            buf = nb;
            cap *= 2;
        }
    }
    int bad = ferror(f);
    fclose(f);
    if (!buf || bad) {
        free(buf);
        set_err(errmsg, "cannot read %s%s", path, buf ? "" : " (too large or out of memory)");
        return -1;
    }
    b->data = buf;
    b->len = n;
    return 0;
}

/* K variants of one PNG: decoded in its own layout (gray, gray+alpha as RGBA,
 * RGB, RGBA; 8 bits), perturbed, re-encoded without any metadata. */
static int make_variants(const char *path, int K, uint64_t key, int stim, Blob *out, char **errmsg)
{
    png_image pi;
    memset(&pi, 0, sizeof pi);
    pi.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&pi, path)) {
        set_err(errmsg, "%s: not a PNG (protocol.image_variants needs PNG stimuli; 0 serves"
                        " the files as they are): %s", path, pi.message);
        return -1;
    }
    int color = (pi.format & PNG_FORMAT_FLAG_COLOR) != 0;
    int alpha = (pi.format & PNG_FORMAT_FLAG_ALPHA) != 0;
    png_uint_32 fmt = alpha ? PNG_FORMAT_RGBA : color ? PNG_FORMAT_RGB : PNG_FORMAT_GRAY;
    int ch = alpha ? 4 : color ? 3 : 1;
    pi.format = fmt;
    size_t stride = (size_t)pi.width * (size_t)ch, size = stride * pi.height;
    unsigned char *base = malloc(size ? size : 1), *px = malloc(size ? size : 1);
    if (!base || !px || !png_image_finish_read(&pi, NULL, base, 0, NULL)) {
        set_err(errmsg, "%s: cannot decode: %s", path, base && px ? pi.message : "out of memory");
        png_image_free(&pi);
        free(base);
        free(px);
        return -1;
    }
    size_t n_px = (size_t)pi.width * pi.height;
    Blob file = {0};
    int rc = read_file(path, &file, errmsg);
    for (int v = 0, attempt = 0; v < K && rc == 0; attempt++) {
        if (attempt >= 16) {
            set_err(errmsg, "%s: too small for %d distinct variants (protocol.image_variants)",
                    path, K);
            rc = -1;
            break;
        }
        memcpy(px, base, size);
        /* About 1 pixel in 64 changes by ±1 on one colour channel (never alpha). */
        uint64_t st = mix64(key ^ ((uint64_t)stim << 20) ^ ((uint64_t)attempt << 40) ^ (uint64_t)v);
        for (size_t p = 0; p < n_px; p++) {
            st = mix64(st);
            if ((st & 63) != 0)
                continue;
            int c = color ? (int)((st >> 8) % 3) : 0;
            unsigned char *b = &px[p * (size_t)ch + (size_t)c];
            int up = (st >> 16) & 1;
            if (*b == 255)
                up = 0;
            else if (*b == 0)
                up = 1;
            *b = (unsigned char)(*b + (up ? 1 : -1));
        }
        png_image wi;
        memset(&wi, 0, sizeof wi);
        wi.version = PNG_IMAGE_VERSION;
        wi.width = pi.width;
        wi.height = pi.height;
        wi.format = fmt;
        png_alloc_size_t len = 0;
        if (!png_image_write_to_memory(&wi, NULL, &len, 0, px, 0, NULL) ||
            !(out[v].data = malloc(len)) ||
            !png_image_write_to_memory(&wi, out[v].data, &len, 0, px, 0, NULL)) {
            set_err(errmsg, "%s: cannot encode variant %d: %s", path, v,
                    wi.message[0] ? wi.message : "out of memory");
            rc = -1;
        } else {
            out[v].len = (size_t)len;
            /* Every variant differs from the file and from the others, byte for byte. */
            int same = out[v].len == file.len && !memcmp(out[v].data, file.data, file.len);
            for (int u = 0; u < v && !same; u++)
                same = out[u].len == out[v].len && !memcmp(out[u].data, out[v].data, out[v].len);
            if (same) {
                free(out[v].data);
                out[v].data = NULL;
                out[v].len = 0;
            } else {
                v++;
                attempt = -1;
            }
        }
        png_image_free(&wi);
    }
    free(file.data);
    png_image_free(&pi);
    free(base);
    free(px);
    return rc;
}

static uint32_t crc32_png(const unsigned char *p, size_t n)
{
    uint32_t c = 0xffffffffu;
    for (size_t i = 0; i < n; i++) {
        c ^= p[i];
        for (int k = 0; k < 8; k++)
            c = c & 1 ? 0xedb88320u ^ (c >> 1) : c >> 1;
    }
    return c ^ 0xffffffffu;
}

static void put32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)(v >> 24);
    p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8);
    p[3] = (unsigned char)v;
}

/* Every variant of every stimulus gets the same length, so Content-Length
 * says nothing: a private ancillary chunk "paDd" of zeros goes before IEND
 * (decoders skip unknown ancillary chunks). The padded length is the largest
 * variant's plus one chunk header. */
static int pad_to_one_size(Blob *blobs, size_t n, char **errmsg)
{
    size_t target = 0;
    for (size_t b = 0; b < n; b++)
        if (blobs[b].len > target)
            target = blobs[b].len;
    target += 12; /* length, type, CRC of the padding chunk */
    for (size_t b = 0; b < n; b++) {
        Blob *bl = &blobs[b];
        if (!bl->data)
            continue; /* a stimulus without a 2x copy */
        if (bl->len < 12 + 8 || memcmp(bl->data + bl->len - 12, "\0\0\0\0IEND", 8)) {
            set_err(errmsg, "a re-encoded PNG does not end with IEND");
            return -1;
        }
        size_t pad = target - bl->len - 12; /* the chunk's data length */
        unsigned char *nd = malloc(target);
        if (!nd) {
            set_err(errmsg, "out of memory");
            return -1;
        }
        size_t head = bl->len - 12; /* everything before IEND */
        memcpy(nd, bl->data, head);
        unsigned char *c = nd + head;
        put32(c, (uint32_t)pad);
        memcpy(c + 4, "paDd", 4);
        memset(c + 8, 0, pad);
        put32(c + 8 + pad, crc32_png(c + 4, 4 + pad));
        memcpy(c + 12 + pad, bl->data + head, 12); /* IEND */
        free(bl->data);
        bl->data = nd;
        bl->len = target;
    }
    return 0;
}

WireImages *wire_images_load(const Config *cfg, char **errmsg)
{
    int K = cfg->protocol.image_variants;
    WireImages *w = calloc(1, sizeof *w);
    if (!w) {
        set_err(errmsg, "out of memory");
        return NULL;
    }
    w->n_stimuli = cfg->n_stimuli;
    w->K = K > 0 ? K : 1;
    w->blobs = calloc((size_t)w->n_stimuli * (size_t)w->K, sizeof *w->blobs);
    w->blobs2 = calloc((size_t)w->n_stimuli * (size_t)w->K, sizeof *w->blobs2);
    w->types = calloc((size_t)w->n_stimuli + 1, sizeof *w->types);
    if (!w->blobs || !w->blobs2 || !w->types) {
        set_err(errmsg, "out of memory");
        goto fail;
    }
    /* The perturbation key: from sampling.seed when set (reproducible runs),
     * else fresh, so the pixel pattern is not known in advance. */
    uint64_t key = 0;
    if (cfg->sampling.seed)
        key = mix64((uint64_t)cfg->sampling.seed ^ 0x77697265ULL);
    else if (os_random(&key, sizeof key) < 0) {
        set_err(errmsg, "cannot read /dev/urandom");
        goto fail;
    }
    for (int j = 0; j < 2 * w->n_stimuli; j++) {
        /* j < n: the images; then the 2x ones, where the config has them. The
         * files are the resolved paths (under stimuli_dir or static_dir). */
        int i = j % w->n_stimuli, hi = j >= w->n_stimuli;
        const char *file = hi ? cfg->stimuli[i].file_2x : cfg->stimuli[i].file;
        if (hi && !file)
            continue;
        Blob *dst = hi ? w->blobs2 : w->blobs;
        /* (a Config built by hand, without config_load, has no resolved file) */
        char *path = file ? xstrdup(file) : xasprintf("%s/%s", cfg->static_dir, cfg->stimuli[i].image);
        char *e = NULL;
        int rc = -1;
        if (!path)
            set_err(&e, "out of memory");
        else if (K > 0)
            rc = make_variants(path, K, key, i, &dst[(size_t)i * (size_t)w->K], &e);
        else
            rc = read_file(path, &dst[(size_t)i * (size_t)w->K], &e);
        w->types[i] = K > 0 ? "image/png" : type_of(cfg->stimuli[i].image);
        free(path);
        if (rc < 0) {
            set_err(errmsg, "stimuli[%d] (%s): %s", i, cfg->stimuli[i].id, e ? e : "error");
            free(e);
            goto fail;
        }
    }
    /* The 1x and the 2x images (srcset) each padded to their own one length. */
    size_t n_blobs = (size_t)w->n_stimuli * (size_t)w->K;
    if (K > 0 && cfg->protocol.image_padding &&
        (pad_to_one_size(w->blobs, n_blobs, errmsg) < 0 || pad_to_one_size(w->blobs2, n_blobs, errmsg) < 0))
        goto fail;
    for (size_t b = 0; b < (size_t)w->n_stimuli * (size_t)w->K; b++)
        w->total += w->blobs[b].len + w->blobs2[b].len;
    return w;
fail:
    wire_images_free(w);
    return NULL;
}

void wire_images_free(WireImages *w)
{
    if (!w)
        return;
    if (w->blobs)
        for (size_t b = 0; b < (size_t)w->n_stimuli * (size_t)w->K; b++)
            free(w->blobs[b].data);
    free(w->blobs);
    if (w->blobs2)
        for (size_t b = 0; b < (size_t)w->n_stimuli * (size_t)w->K; b++)
            free(w->blobs2[b].data);
    free(w->blobs2);
    free(w->types);
    free(w);
}

int wire_images_variants(const WireImages *w) { return w->K; }

size_t wire_images_bytes(const WireImages *w) { return w ? w->total : 0; }

const unsigned char *wire_images_get(const WireImages *w, int stim, int variant, size_t *len,
                                     const char **content_type)
{
    if (!w || stim < 0 || stim >= w->n_stimuli || variant < 0 || variant >= w->K)
        return NULL;
    const Blob *b = &w->blobs[(size_t)stim * (size_t)w->K + (size_t)variant];
    *len = b->len;
    if (content_type)
        *content_type = w->types[stim];
    return b->data;
}

const unsigned char *wire_images_get_2x(const WireImages *w, int stim, int variant, size_t *len,
                                        const char **content_type)
{
    if (!w || stim < 0 || stim >= w->n_stimuli || variant < 0 || variant >= w->K)
        return NULL;
    const Blob *b = &w->blobs2[(size_t)stim * (size_t)w->K + (size_t)variant];
    if (!b->data)
        return wire_images_get(w, stim, variant, len, content_type);
    *len = b->len;
    if (content_type)
        *content_type = w->types[stim];
    return b->data;
}

/* The variant at position p: a keyed hash, skipping the forbidden ones
 * (sorted ascending, distinct, < K, fewer than K). */
static int pick(int K, uint64_t h, const int *forbid, int n_forbid)
{
    int k = (int)(h % (uint64_t)(K - n_forbid));
    for (int i = 0; i < n_forbid; i++)
        if (forbid[i] <= k)
            k++;
    return k;
}

static void plain_variants(int K, int64_t salt, int64_t trial, const int shown[3], int out[3])
{
    for (int p = 0; p < 3; p++) {
        uint64_t h = mix64(mix64((uint64_t)salt ^ 0x5eed) ^ ((uint64_t)trial << 2) ^ (uint64_t)p);
        int forbid[2], nf = 0;
        for (int q = 0; q < p; q++) /* the same stimulus twice in a trial: distinct bytes */
            if (shown[q] == shown[p] && nf < K - 1) {
                int f = out[q], dup = 0;
                for (int i = 0; i < nf; i++)
                    dup |= forbid[i] == f;
                if (!dup)
                    forbid[nf++] = f;
            }
        if (nf == 2 && forbid[0] > forbid[1]) {
            int x = forbid[0];
            forbid[0] = forbid[1];
            forbid[1] = x;
        }
        out[p] = pick(K, h, forbid, nf);
    }
}

void wire_trial_variants(int K, int64_t salt, int64_t trial, const int shown[3],
                         int64_t orig_trial, const int orig_shown[3], int out[3])
{
    if (K <= 1) {
        out[0] = out[1] = out[2] = 0;
        return;
    }
    plain_variants(K, salt, trial, shown, out);
    if (!orig_trial || !orig_shown)
        return;
    int orig[3];
    plain_variants(K, salt, orig_trial, orig_shown, orig);
    for (int p = 0; p < 3; p++)
        for (int q = 0; q < 3; q++)
            if (orig_shown[q] == shown[p]) {
                uint64_t h = mix64(mix64((uint64_t)salt ^ 0x7e9ea7) ^ ((uint64_t)trial << 2) ^ (uint64_t)p);
                int forbid[1] = {orig[q]};
                out[p] = pick(K, h, forbid, 1);
                break;
            }
}

json_t *wire_image_url(const char *token, const char *trial_public_id, int pos)
{
    char url[256];
    snprintf(url, sizeof url, "api/v1/sessions/%s/trials/%s/images/%d", token, trial_public_id, pos);
    return json_string(url);
}

json_t *wire_image_url_2x(const char *token, const char *trial_public_id, int pos)
{
    char url[256];
    snprintf(url, sizeof url, "api/v1/sessions/%s/trials/%s/images/%d@2x", token, trial_public_id, pos);
    return json_string(url);
}
