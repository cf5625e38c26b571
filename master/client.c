/* client.c: the farm client commands (being written; see issue 3). */
#include "client.h"
int client_main(const char *cmd, int argc, char **argv)
{
    (void)cmd; (void)argc; (void)argv;
    return -1;
}
