semsafe_add_test(test_model SOURCES test_model.cpp LABELS model)
