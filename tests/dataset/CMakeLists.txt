ds_add_test(dataset_tests SOURCES dataset_test.cpp journal_test.cpp LIBS ds_dataset)
