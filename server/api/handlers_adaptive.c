/* handlers_adaptive.c: the admin endpoints of the adaptive scheme (§5.2;
 * Bearer token checked by the router):
 *   GET /api/v1/admin/batches[?K=1]  one entry per batch: metrics, triplets
 *                                    with their information gain, the
 *                                    embedding the choice used (K with K=1);
 *   GET /api/v1/admin/embedding      the current and the final embedding. */
#include <stdlib.h>
#include <string.h>

#include "handlers.h"
#include "store_embedding.h"

enum MHD_Result handle_admin_batches(Request *r)
{
    const char *k = MHD_lookup_connection_value(r->conn, MHD_GET_ARGUMENT_KIND, "K");
    int with_K = k && (!strcmp(k, "1") || !strcmp(k, "true"));
    json_t *out = NULL;
    char *err = NULL;
    if (store_batches_json(r->app->store, with_K, &out, &err) < 0) {
        return http_reply_internal(r, err);
    }
    return http_reply_json(r, MHD_HTTP_OK, out);
}

enum MHD_Result handle_admin_embedding(Request *r)
{
    json_t *out = NULL;
    char *err = NULL;
    if (store_embedding_json(r->app->store, &out, &err) < 0) {
        return http_reply_internal(r, err);
    }
    return http_reply_json(r, MHD_HTTP_OK, out);
}
