/* fuzz_config.c: libFuzzer harness for config_load (server/core/config.c).
 * The input is written as the config file into a folder that also holds
 * static/ with five images (s0.png .. s4.png), so that valid stimulus lists
 * get past the file checks. Properties: no crash or leak; an error names the
 * file first; a loaded config satisfies the documented cross-checks. */
#include "fuzz_util.h"

#include "config.h"

static char cfg_path[128];

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    const char *dir = fuzz_tmpdir();
    char p[160];
    snprintf(p, sizeof p, "%s/static", dir);
    mkdir(p, 0700);
    for (int i = 0; i < 5; i++) {
        snprintf(p, sizeof p, "%s/static/s%d.png", dir, i);
        fuzz_write(p, "png", 3);
    }
    snprintf(p, sizeof p, "%s/extra.bin", dir);
    fuzz_write(p, "x", 1);
    snprintf(cfg_path, sizeof cfg_path, "%s/config.json", dir);
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_write(cfg_path, data, size);
    char *err = NULL;
    Config *cfg = config_load(cfg_path, &err);
    if (!cfg) {
        FUZZ_CHECK(err != NULL);
        FUZZ_CHECK(!strncmp(err, cfg_path, strlen(cfg_path))); /* names the file */
        free(err);
        return 0;
    }
    FUZZ_CHECK(err == NULL);
    FUZZ_CHECK(cfg->n_stimuli >= 3);
    for (int i = 0; i < cfg->n_stimuli; i++) {
        FUZZ_CHECK(cfg->stimuli[i].id && cfg->stimuli[i].image);
        FUZZ_CHECK(config_stimulus_index(cfg, cfg->stimuli[i].id) == i); /* ids unique */
    }
    for (int i = 0; i < cfg->n_training; i++) {
        const ConfigTraining *t = &cfg->training[i];
        FUZZ_CHECK(t->pair[0] >= 0 && t->pair[0] < t->pair[1] && t->pair[1] <= 2);
        for (int k = 0; k < 3; k++)
            FUZZ_CHECK(t->stim[k] >= 0 && t->stim[k] < cfg->n_stimuli);
    }
    const ProtocolConfig *p = &cfg->protocol;
    FUZZ_CHECK(p->training_trials <= cfg->n_training);
    FUZZ_CHECK(p->validation_trials <= p->test_trials);
    FUZZ_CHECK(p->test_trials <= cfg->sampling.batch_size);
    FUZZ_CHECK(cfg->database && cfg->static_dir && cfg->public_url && cfg->listen_address);
    config_free(cfg);
    return 0;
}
