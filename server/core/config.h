/* config.h: the experiment config (a JSON file), loaded and validated at start.
 *
 * The schema is config/example.json. Keys beginning with "//" are comments;
 * any other unknown key is an error. Every error names the file and the key
 * (e.g. "demo.json: protocol.delay_ms: must be an integer in [0, 600000]").
 * Relative paths (database, static_dir, stimuli[].data) resolve against the
 * config file's folder; stimuli[].image is a path under stimuli_dir when it is
 * set (then served at /study/...), else under static_dir.
 */
#ifndef TRIAD_CONFIG_H
#define TRIAD_CONFIG_H

#include <stdint.h>

typedef struct {
    char *id;    /* unique, [A-Za-z0-9._-]+ */
    char *image; /* URL path under static_dir, e.g. "stimuli/m/chrome.png" */
    char *data;  /* resolved path of the optional extra data file, or NULL */
    char *file;  /* resolved path of the image file (under stimuli_dir or static_dir) */
    char *image_2x;  /* URL path of the optional double-resolution image (srcset), or NULL */
    char *file_2x;   /* its resolved file path, or NULL */
} ConfigStimulus;

/* One question of the optional end-of-study questions step (study.questions). */
typedef struct {
    char *id;       /* [A-Za-z0-9._-]+, the export column */
    char *label;    /* shown to the participant */
    char *type;     /* "text", "number" or "choice" */
    char **options; /* type "choice": n_options strings */
    int n_options;
    int required;   /* bool */
} ConfigQuestion;

/* What the participant page shows: the study's own text and wording. */
typedef struct {
    char *title;
    char *contact;           /* who to write to; shown on consent and error screens */
    char *consent_file;      /* resolved path, "" = the page's built-in text */
    char *instructions_file; /* resolved path, "" = the page's built-in text */
    char *consent_html;      /* the file's text, NULL if none */
    char *instructions_html; /* the file's text, NULL if none */
    char *item;              /* wording: one stimulus ("picture") */
    char *items;             /* wording: several ("pictures") */
    int break_every;         /* a rest break every k test trials; 0 = none */
    int show_time_remaining; /* bool */
    int seconds_per_trial;   /* looking and answering beyond delay_ms, for the duration estimate */
    char *fallback_code;     /* shown on the error page; "" = none */
    int kiosk;               /* bool: lab use, no platform ids, a fresh participant each time */
    int preview[3];          /* stimulus indices of the MTurk preview's example trial */
    ConfigQuestion *questions;
    int n_questions;
} StudyConfig;

/* Prolific's fixed completion codes, per outcome; "" = the session's own code. */
typedef struct {
    char *completed_code;    /* accepted and rejected_validation: they did the work */
    char *screened_out_code; /* rejected_training */
    char *failure_code;      /* a failure on our side: shown on the error page */
} ProlificConfig;

typedef struct {
    int stim[3]; /* stimulus indices as listed in the config */
    int pair[2]; /* the correct positions into stim, pair[0] < pair[1] */
} ConfigTraining;

typedef struct {
    int delay_ms;
    int training_trials;
    int training_max_errors;
    int test_trials;
    int validation_trials;
    double validation_min_consistency; /* the paper's rule */
    char *screening;          /* "fair" (server/README.md "Screening") or "paper" (§4: consistency only) */
    char *screening_action;   /* fair rule, a session that agrees with nothing: "reject" or "flag" */
    int assignment_timeout_s;
    int allow_repeat_workers; /* bool */
    char *completion_code;    /* "" = a random code per session */
    int image_variants;       /* K pixel variants per stimulus on the wire; 0 = the files */
    int image_padding;        /* bool: pad every variant to one length */
} ProtocolConfig;

/* Who may take part: the study's entry key and the rate limits. */
typedef struct {
    char *entry_key;             /* "" = none; else the participant link must carry key=... */
    int session_starts_per_ip;   /* new sessions per client address per window; 0 = no limit */
    int session_start_window_s;
    int admin_failures_per_ip;   /* failed admin authentications per address per window */
    int admin_failure_window_s;
} AccessConfig;

typedef struct {
    int batch_size;
    int responses_per_triplet;
    int max_iterations;
    double min_mean_info_gain;
    double min_prediction_change; /* adaptive: converged when fewer than this fraction of probe
                                     triplets change answer between refits (0 = off) */
    double early_start;   /* start choosing the next batch once this fraction of the current
                             batch's accepted responses is in (0 = only once it completes) */
    double early_margin;  /* ... and it is expected to complete within this many times the last
                             steps' wall time (0 = as soon as early_start is in) */
    char *selector; /* "adaptive" or "random" */
    double lambda;        /* λ at lambda_responses responses (the paper's 26 at 15 x 400 x 5) */
    double lambda_responses; /* W0: the responses at which lambda holds */
    double lambda_power;  /* the refits' λ = lambda · (W / W0)^power, W the responses so far
                             (0 = λ fixed, the paper's; default 0.5, measured) */
    double sample_power;  /* adaptive: a batch is drawn in proportion to IG^power (0 = the top IG) */
    int epig_targets;     /* adaptive: > 0 ranks candidates by their EPIG about this many random
                             triplets instead of their IG (analysis/infogain.h); 0 = by IG */
    double min_agreement; /* adaptive: below this fitted agreement a batch is random */
    char *response_model; /* "softmax" or "crowd_kernel" (adaptive selector) */
    int final_cv;         /* bool: λ cross-validation on the final data */
    int rescore_asked;    /* bool: asked triplets stay adaptive candidates (default 0) */
    int dimensions;
    int refine_iterations; /* every fit's X refined to the response model's most probable
                              embedding in at most this many steps (analysis/map_refine.h);
                              0 = the GNMDS fit's U Σ^½ as it is */
    int64_t seed;   /* 0 = from the clock/OS */
} SamplingConfig;

/* The perceptual space: paths are as written in the file ("" =
 * unset); server/space/space_live.c resolves them against Config.dir. */
typedef struct {
    int dimensions;      /* axes of the space, capped by the embedding's (default 4) */
    double length_scale; /* l of Eq. 11; 0 = from the data */
    double mu;           /* μ of Eq. 11; 0 = from the data (leave-one-out) */
    char *embedding;     /* a `triad fit` JSON/CSV used until a final embedding exists */
    char *images;        /* folder of ID.png display renders; "" = the stimuli's images */
    char *brdf_dir;      /* folder of ID.binary MERL BRDFs; "" = stimuli[].data if all set */
} SpaceConfig;

typedef struct {
    char *path;            /* the config file as given */
    char *dir;             /* its folder */
    char *name;
    char *listen_address;
    int listen_port;       /* 0 = any free port */
    int listen_timeout_s;  /* idle connection timeout (slow or stalled clients) */
    int listen_request_timeout_s; /* a request's headers and body must arrive within this */
    int listen_max_connections;        /* at most this many open connections */
    int listen_max_connections_per_ip; /* per client address; 0 = no limit */
    int listen_threads;    /* HTTP worker threads */
    char *listen_trusted_proxies;       /* as given: addresses/CIDRs, "" = none */
    struct ProxyList *trusted_proxies;  /* parsed from it (client_addr.h); owned */
    char *database;        /* resolved */
    char *admin_token_env;
    char *static_dir;      /* resolved */
    char *stimuli_dir;     /* resolved; "" = stimuli are under static_dir. Served at /study/ */
    char *public_url;      /* without a trailing '/'; defaults to http://address:port */
    int public_url_set;    /* whether the config gave public_url (else it is the default) */
    ConfigStimulus *stimuli;
    int n_stimuli;
    ConfigTraining *training;
    int n_training;
    ProtocolConfig protocol;
    SamplingConfig sampling;
    char *kind;            /* "triplet" (default) or "matching" */
    struct MatchConfig *matching; /* kind "matching": the matching section (match_config.h), else NULL */
    StudyConfig study;
    ProlificConfig prolific;
    AccessConfig access;
    SpaceConfig space;
} Config;

/* Loads and validates the config at path. Returns a new Config (free with
 * config_free), or NULL with *errmsg set (the caller frees it). Checks that
 * every stimulus image exists under static_dir and every data file exists. */
Config *config_load(const char *path, char **errmsg);

/* Frees cfg and everything it owns; NULL is fine. */
void config_free(Config *cfg);

/* Estimated minutes for one participant: every trial's delay_ms plus
 * study.seconds_per_trial, plus two minutes of reading; rounded up. */
int config_estimated_minutes(const Config *cfg);

/* Index of the stimulus with this id, or -1. */
int config_stimulus_index(const Config *cfg, const char *id);

#endif
