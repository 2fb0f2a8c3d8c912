semsafe_add_test(model_test SOURCES model_test.cpp LABELS model)
