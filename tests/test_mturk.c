/* test_mturk.c: ExternalQuestion XML (namespace, escaping, URL checks) and
 * the review decision behind the assignments CSV. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "mturk.h"

static void question_has_namespace_url_and_height(void **state)
{
    (void)state;
    char *xml = NULL, *err = NULL;
    assert_int_equal(mturk_external_question("https://example.org/triad/", 650, 0, &xml, &err), 0);
    assert_null(err);
    const char *want =
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
        "<ExternalQuestion xmlns=\"http://mechanicalturk.amazonaws.com/"
        "AWSMechanicalTurkDataSchemas/2006-07-14/ExternalQuestion.xsd\">\n"
        "  <ExternalURL>https://example.org/triad/</ExternalURL>\n"
        "  <FrameHeight>650</FrameHeight>\n"
        "</ExternalQuestion>\n";
    assert_string_equal(xml, want);
    free(xml);
}

static void url_is_xml_escaped(void **state)
{
    (void)state;
    char *xml = NULL, *err = NULL;
    assert_int_equal(
        mturk_external_question("https://h.example/p?a=1&b=<2>&c=\"q\"&d='s'", 0, 0, &xml, &err),
        0);
    assert_non_null(strstr(xml, "<ExternalURL>https://h.example/p?a=1&amp;b=&lt;2&gt;"
                                "&amp;c=&quot;q&quot;&amp;d=&apos;s&apos;</ExternalURL>"));
    assert_non_null(strstr(xml, "<FrameHeight>0</FrameHeight>"));
    /* No raw ampersand survives anywhere in the document. */
    for (const char *p = strchr(xml, '&'); p; p = strchr(p + 1, '&'))
        assert_true(!strncmp(p, "&amp;", 5) || !strncmp(p, "&lt;", 4) || !strncmp(p, "&gt;", 4) ||
                    !strncmp(p, "&quot;", 6) || !strncmp(p, "&apos;", 6));
    free(xml);
}

static void http_needs_allow_http(void **state)
{
    (void)state;
    char *xml = NULL, *err = NULL;
    assert_int_equal(mturk_external_question("http://127.0.0.1:8080/", 800, 0, &xml, &err), -1);
    assert_null(xml);
    assert_non_null(strstr(err, "https"));
    free(err);
    err = NULL;
    assert_int_equal(mturk_external_question("http://127.0.0.1:8080/", 800, 1, &xml, &err), 0);
    assert_non_null(strstr(xml, "<ExternalURL>http://127.0.0.1:8080/</ExternalURL>"));
    free(xml);
}

static void bad_urls_and_heights_are_refused(void **state)
{
    (void)state;
    const char *bad[] = {"", "ftp://x.org/", "example.org", "https://", "https:///path",
                         "https://a.org/x y", "https://a.org/\n", "https://a.org/\x7f"};
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
        char *xml = NULL, *err = NULL;
        assert_int_equal(mturk_external_question(bad[i], 800, 1, &xml, &err), -1);
        assert_null(xml);
        assert_non_null(err);
        free(err);
    }
    char *xml = NULL, *err = NULL;
    assert_int_equal(mturk_external_question(NULL, 800, 0, &xml, &err), -1);
    free(err);
    err = NULL;
    assert_int_equal(mturk_external_question("https://a.org/", -1, 0, &xml, &err), -1);
    assert_non_null(strstr(err, "frame-height"));
    free(err);
}

static void decisions_follow_outcome(void **state)
{
    (void)state;
    char *reason = NULL;
    int mask = MTURK_REJECT_VALIDATION;
    assert_int_equal(mturk_decide("accepted", "A1", mask, 0, 2, 1.0, 0.8, &reason), MTURK_APPROVE);
    assert_null(reason);
    /* Failing training is paid by default: the worker did all we let them. */
    assert_int_equal(mturk_decide("rejected_training", "A2", mask, 3, 2, -1, 0.8, &reason),
                     MTURK_APPROVE);
    assert_null(reason);
    assert_int_equal(mturk_decide("rejected_validation", "A3", mask, 0, 2, 0.6, 0.8, &reason),
                     MTURK_REJECT);
    assert_non_null(strstr(reason, "60%"));
    assert_non_null(strstr(reason, "80%"));
    free(reason);
    mask |= MTURK_REJECT_TRAINING;
    assert_int_equal(mturk_decide("rejected_training", "A2", mask, 3, 2, -1, 0.8, &reason),
                     MTURK_REJECT);
    assert_non_null(strstr(reason, "3 of the practice"));
    assert_non_null(strstr(reason, "at most 2"));
    free(reason);
    assert_int_equal(mturk_decide("rejected_validation", "A3", 0, 0, 2, 0.6, 0.8, &reason),
                     MTURK_APPROVE);
}

static void unfinished_and_non_mturk_are_skipped(void **state)
{
    (void)state;
    char *reason = NULL;
    int mask = MTURK_REJECT_VALIDATION | MTURK_REJECT_TRAINING;
    assert_int_equal(mturk_decide("experiment", "A1", mask, 0, 2, -1, 0.8, &reason), MTURK_SKIP);
    assert_int_equal(mturk_decide("training", "A1", mask, 0, 2, -1, 0.8, &reason), MTURK_SKIP);
    assert_int_equal(mturk_decide("accepted", NULL, mask, 0, 2, 1, 0.8, &reason), MTURK_SKIP);
    assert_int_equal(mturk_decide("accepted", "", mask, 0, 2, 1, 0.8, &reason), MTURK_SKIP);
    assert_int_equal(
        mturk_decide("accepted", "ASSIGNMENT_ID_NOT_AVAILABLE", mask, 0, 2, 1, 0.8, &reason),
        MTURK_SKIP);
    assert_int_equal(mturk_decide(NULL, "A1", mask, 0, 2, 1, 0.8, &reason), MTURK_SKIP);
    assert_null(reason);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(question_has_namespace_url_and_height),
        cmocka_unit_test(url_is_xml_escaped),
        cmocka_unit_test(http_needs_allow_http),
        cmocka_unit_test(bad_urls_and_heights_are_refused),
        cmocka_unit_test(decisions_follow_outcome),
        cmocka_unit_test(unfinished_and_non_mturk_are_skipped),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
