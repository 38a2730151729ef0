<model name="arm"><link name="a"/></model>
