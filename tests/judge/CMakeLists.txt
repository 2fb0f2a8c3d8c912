# The independent judge: closed forms and peer checks (label "judge").
semsafe_add_test(judge_test SOURCES judge_test.cpp LIBS semsafe_judge LABELS judge)
